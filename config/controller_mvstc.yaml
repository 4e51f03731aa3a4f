# MVSTC (pos_controller/controller_node): the paper's multivariable self-tuning controller,
# explicit form, with the independent PID as the guard's bumpless fallback: experiments list
# controller_pid.yaml (the PID gains) first, then this file. One file for the unloaded and
# the loaded stage. How the values were chosen: docs/mvstc.md.
/**/controller:
  ros__parameters:
    control_law: mvstc               # 'pid' <-> 'mvstc' can be switched while running
    u_limit_v: 5.0
    mvstc:
      form: explicit                 # identify G0, G1, B0, B1, c; H from the current B0
      weighting: relative_steady_state   # rho |B0 (U - U_ss)|^2: offset-free, scales with B0
      initial_model: zoh_fit         # LS fit to the exact ZOH of Eq. 27 (eq30_printed: the paper's)
      mu: 7.5                        # weighting 'paper' only [urad/V]
      rho: 10.0
      rho_gain_exponent: 0.4         # rho x (|B0| / |B0 initial|)^0.4: 10 unloaded, about 2 loaded
      forgetting: 1.0                # drift (random walk) instead of forgetting
      initial_covariance_y: 1.0e-8
      initial_covariance_u: 1.0e-2
      initial_covariance_c: 100.0
      drift_y: 0.0
      drift_u: 0.0
      drift_c: 1.0e-3                # the offset the hysteresis leaves moves fast
      noise_variance_urad2: 0.5      # sensor noise (0.71 urad rms)
      dead_zone_urad: 0.0
      # A sensor glitch is not learned: a prediction error above 20 x 0.71 = 14.1 urad with no
      # other in the 20 samples before it (after 100 updates: the initial model converging).
      outlier_threshold_sigma: 20.0
      outlier_window: 20
      outlier_warmup_updates: 100
      b0_min_fraction: 1.0e-3
      max_coupling: 0.2
      measurement_delay_steps: 0     # match the plant's sensor_delay_steps
      estimator: instrumental_variable   # least_squares is biased by sensor noise
      instrument_reset_urad: 50.0
      # Observer polynomial T = (1 - t z^-1)^2 of the predictor: 0 = T = 1 (the paper's C = I).
      observer_pole: 0.0
      # Model switching: a second candidate, the loaded stage (loaded_frequency_hz), taken
      # when it predicts the measurements four times better (mean square) while the active
      # model's rms prediction error is above 5 urad; a switched-to model keeps its dynamics
      # and adapts its constant. With it, the loaded stage is within 3 urad (docs/mvstc.md).
      model_switching: true
      alternate_observer_pole: 0.8   # the loaded stage's noise gain is 65x larger: filter it
      switch_ratio: 0.25
      switch_min_error_urad: 5.0
      switch_time_constant_steps: 20
      loaded_frequency_hz: 87.0      # the FEA's loaded tilt mode
    guard:                           # the hand-over is to a PID checked stable (or a hold)
      enabled: true
      max_prediction_error_urad: 100.0   # a mount's transient reaches about 70 urad
      error_steps: 20
      max_parameter_jump: 2.0
      saturated_steps: 1000          # a mount saturates the input for up to 240 steps
      handback_s: 0.005
    diagnostics_every_steps: 1
