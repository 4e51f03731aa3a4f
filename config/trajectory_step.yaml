# A 200 urad step at t = 10 ms (pos_trajectory/trajectory_node); the experiment picks the
# axis with a parameter override (axis: x or y).
/**/trajectory:
  ros__parameters:
    shape: step
    axis: x
    amplitude_urad: 200.0
    step_time_s: 0.01
