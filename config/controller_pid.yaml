# Independent-axis PID (pos_controller/controller_node), the paper's baseline.
# Found by tools/tune_pid.py (make tune-pid): for each axis, the largest loop gain at the
# circle's 1 Hz with peak sensitivity Ms <= 2 (gain margin >= 6 dB, phase margin >= 29 deg)
# up to Nyquist and every closed-loop pole inside the unit circle, by a global search over
# Kp >= 0, Ki, Kd and tau >= 0 on the exact ZOH of Eq. 27; the full 2x2 loop is stable.
# The search drives P and the derivative filter to zero: an integral controller with
# derivative damping, |L(1 Hz)| = 804 (x) and 827 (y). The paper's gains (P 0.051,
# I 20.56, D 1e-5) are unstable in these units (docs/mvstc.md, "The PID baseline").
/**/controller:
  ros__parameters:
    control_law: pid
    u_limit_v: 5.0
    pid_x:
      kp_v_per_rad: 0.0
      ki_v_per_rad_s: 2.10e+7
      kd_v_s_per_rad: 1.13
      derivative_filter_s: 0.0
    pid_y:
      kp_v_per_rad: 0.0
      ki_v_per_rad_s: 2.21e+7
      kd_v_s_per_rad: 1.19
      derivative_filter_s: 0.0
    diagnostics_every_steps: 1
