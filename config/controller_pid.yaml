# Independent-axis PID (pos_controller/controller_node), the paper's baseline.
# The paper's gains (P 0.051, I 20.56, D 1e-5) are unstable in these units; these were
# found by tools/tune_pid.py on the exact discrete plant: the largest loop gain at 1 Hz
# with peak sensitivity Ms <= 2 (gain margin >= 6 dB, phase margin >= 29 deg) and every
# closed-loop pole inside the unit circle. The search sets P = 0: any proportional gain
# above ~0.05/K excites the 710 Hz resonance (zeta = 0.008) before it helps at 1 Hz.
controller:
  ros__parameters:
    control_law: pid
    u_limit_v: 5.0
    pid_x:
      kp_v_per_rad: 0.0
      ki_v_per_rad_s: 230000.0
      kd_v_s_per_rad: 0.046
      derivative_filter_s: 2.0e-4
    pid_y:
      kp_v_per_rad: 0.0
      ki_v_per_rad_s: 230000.0
      kd_v_s_per_rad: 0.047
      derivative_filter_s: 2.0e-4
    diagnostics_every_steps: 1
