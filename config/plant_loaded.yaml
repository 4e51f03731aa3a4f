# The stage with the 970 g antenna mounted from the start (the paper's FEA: x/y tilt modes
# at about 87 Hz). Inertia x (710/87)^2: every path keeps its damping ratio and DC gain.
# Only the differences from plant.yaml are here; an experiment lists both params files,
# plant.yaml first (later files override earlier ones, as with ros2 run).
/**/plant:
  ros__parameters:
    antenna_load_at_s: 0.0
    loaded_frequency_hz: 87.0
