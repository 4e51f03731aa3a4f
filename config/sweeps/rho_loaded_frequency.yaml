# A study the hand-written sweeps could not afford: MVSTC's rho (8 values) against the loaded
# stage's tilt-mode frequency (8 values, 60-120 Hz; the FEA gives 87 Hz), 20 seeds each:
# 1,280 runs of the 4 s circle with the antenna from the start (make sweep-rho-frequency;
# docs/sweeps.md). The max |e| over t in [2, 4] s.
sweep:
  name: rho_loaded_frequency
  experiment: circle_mvstc_loaded
  grid:
    controller.mvstc.rho: [3.0, 5.0, 10.0, 15.0, 20.0, 30.0, 50.0, 100.0]
    plant.loaded_frequency_hz: {linspace: [60.0, 120.0, 8]}
  seeds: {from: 1, to: 20}
  metrics:
    max_error_urad: {of: max_abs_error, window_s: [2.0, 4.0]}
    rms_error_urad: {of: rms_error, window_s: [2.0, 4.0]}
