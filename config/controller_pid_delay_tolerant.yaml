# The delay-tolerant PID: the knee of the PID's trade-off between delay margin and circle
# error (docs/latency.md; `python tools/delay_margins.py --pid`, `make delay-trade-offs`):
# pos_simulation.pid_design.delay_tolerant_gains(), the notched design x 0.1, both axes
# (test_delay_margin.py checks this file equals it). 2 x 2 delay margin 645 us (6.45
# periods, against the shipped PID's 80 us) and a circle error of 2.71 / 2.76 urad (worst of
# seeds 1-3; shipped 3.35 / 3.28) — but the 200 urad step settles in 15 ms with 43 %
# overshoot (shipped 2.3 ms, 4 %), so it is not the default. For a loop with a large
# latency whose task is tracking (a remote stage, a DAQ): list it after controller_pid.yaml,
#   params_file: [controller_pid.yaml, controller_pid_delay_tolerant.yaml]
# Not as MVSTC's fallback: the guard checks its PID stable on a model without the notch.
/**/controller:
  ros__parameters:
    pid_x:
      kp_v_per_rad: 0.0
      ki_v_per_rad_s: 7.5e+6
      kd_v_s_per_rad: 1.0
      derivative_filter_s: 2.3e-4
      notch_frequency_hz: 687.0
      notch_zero_damping: 0.02
      notch_pole_damping: 4.6
    pid_y:
      kp_v_per_rad: 0.0
      ki_v_per_rad_s: 7.5e+6
      kd_v_s_per_rad: 1.0
      derivative_filter_s: 2.3e-4
      notch_frequency_hz: 687.0
      notch_zero_damping: 0.02
      notch_pole_damping: 4.6
