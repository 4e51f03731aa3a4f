# The report's late mount: the unloaded circle for 30 s with the shipped MVSTC (Bouc-Wen),
# then the antenna; the max |e| over [30.3, 34] s and [31, 34] s, seeds 1-3.
sweep:
  name: late_mount
  experiment: circle_mvstc_load_switch
  duration_s: 34.0
  set:
    plant.antenna_load_at_s: 30.0
  seeds: [1, 2, 3]
  metrics:
    from_0_3_s_urad: {of: max_abs_error, window_s: [30.3, 34.0]}
    from_1_s_urad: {of: max_abs_error, window_s: [31.0, 34.0]}
