# The report's model uncertainty: every path's DC gain, natural frequency and damping ratio
# multiplied by a factor drawn in [0.9, 1.1] (model_perturbation_percent: 10, a new draw per
# seed), seeds 1-20; the shipped MVSTC and PID, designed on the nominal Eq. 27, unloaded and
# loaded; the max |e| over each experiment's report window (t in [1, 4] s unloaded, [2, 4] s
# loaded).
sweep:
  name: uncertainty
  experiment: [circle_mvstc, circle_pid, circle_mvstc_loaded, circle_pid_loaded]
  set:
    plant.model_perturbation_percent: 10.0
  seeds: {from: 1, to: 20}
  metrics:
    max_error_urad: {of: max_abs_error, window_s: report}
