# Identification sweep (pos_trajectory/trajectory_node): 10 Hz - 1 kHz logarithmic chirp,
# x over [0, 1.5] s, then y over [2, 3.5] s; the 0.5 s rests let the 710 Hz mode decay so
# the four paths separate. 10 urad (u = 42 mV) keeps the resonant peak (x62) in range.
/**/trajectory:
  ros__parameters:
    shape: chirp
    axis: xy
    amplitude_urad: 10.0
    chirp_start_hz: 10.0
    chirp_end_hz: 1000.0
    chirp_sweep_s: 1.5
    chirp_segment_s: 2.0
