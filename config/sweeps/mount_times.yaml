# The report's antenna mounted mid-run: the 4 s circle with the shipped MVSTC, the antenna
# mounted at t_m = 0.5-2.5 s every 0.1 s, both hysteresis models, seeds 1-10; the max |e|
# over [t_m + 0.3 s, 4 s] (goal <= 20 urad) and over [t_m + 1 s, 4 s] (goal <= 10 urad).
sweep:
  name: mount_times
  experiment: circle_mvstc_load_switch
  grid:
    plant.antenna_load_at_s: [0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.7,
                              1.8, 1.9, 2.0, 2.1, 2.2, 2.3, 2.4, 2.5]
    plant.hysteresis_model: [bouc_wen, prandtl_ishlinskii]
  seeds: {from: 1, to: 10}
  metrics:
    from_0_3_s_urad:
      of: max_abs_error
      window_s: [{parameter: plant.antenna_load_at_s, plus: 0.3}, 4.0]
    from_1_s_urad:
      of: max_abs_error
      window_s: [{parameter: plant.antenna_load_at_s, plus: 1.0}, 4.0]
