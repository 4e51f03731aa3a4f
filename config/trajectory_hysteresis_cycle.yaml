# Quasi-static full-stroke cycle for the open-loop hysteresis measurement: a 2 Hz sine on x
# of 1203 urad, which the open-loop gain (1 / 240.6 urad/V) turns into u = 5.0 V peak.
# 2 Hz is quasi-static for a 710 Hz stage (its phase lag there is 5e-5 rad).
/**/trajectory:
  ros__parameters:
    shape: sine
    axis: x
    amplitude_urad: 1203.0
    frequency_hz: 2.0
