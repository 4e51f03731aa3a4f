# Open loop (pos_controller/controller_node): u = gain * r(k+1), no feedback, for
# identification (chirp) and hysteresis (quasi-static cycle) runs. The gains are left at
# their defaults, 1 / Eq. 27's DC gain per axis (240.6 and 235.0 urad/V).
/**/controller:
  ros__parameters:
    control_law: open_loop
    u_limit_v: 5.0
    diagnostics_every_steps: 1
