# MVSTC (pos_controller/controller_node): the paper's multivariable self-tuning controller,
# explicit form, with the independent PID as the guard's bumpless fallback: experiments list
# controller_pid.yaml (the PID gains) first, then this file. One file for the unloaded and
# the loaded stage. How the values were chosen: README, "MVSTC".
controller:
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
      b0_min_fraction: 1.0e-3
      max_coupling: 0.2
      measurement_delay_steps: 0     # match the plant's sensor_delay_steps
      estimator: instrumental_variable   # least_squares is biased by sensor noise
      instrument_reset_urad: 50.0
    guard:                           # loose: the PID fallback is unstable with the antenna
      enabled: true
      max_prediction_error_urad: 200.0
      error_steps: 50
      max_parameter_jump: 2.0
      saturated_steps: 6000          # mounting the antenna saturates the input for up to ~0.5 s
      handback_s: 0.005
    diagnostics_every_steps: 1
