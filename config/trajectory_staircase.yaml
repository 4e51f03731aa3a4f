# The paper's resolution test (pos_trajectory/trajectory_node): 8 stairs of 15 urad on
# both axes at once, 100 ms each, after a first 100 ms at 0.
/**/trajectory:
  ros__parameters:
    shape: staircase
    axis: both
    stair_step_urad: 15.0
    stair_dwell_s: 0.1
    stair_count: 8
