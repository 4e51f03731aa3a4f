# The circle with the 970 g antenna mounted (tilt modes at 87 Hz) and the same PID gains:
# unstable there (without the safety step it reaches 13.8 mrad). The safety step's tilt
# envelope stops it at t = 3.4 ms and ramps the drive to 0 V (docs/safety.md): its result
# is "stopped safely at t = ...", not its tracking error.
experiment:
  name: circle_pid_loaded
  expect: stopped_safely
  duration_s: 4.0
  sample_period_s: 1.0e-4
  seed: 1
  output_dir: runs
  stall_timeout_s: 10.0
  report_window_s: [2.0, 4.0]
  metrics: {tracking: {}}
  nodes:
    plant: {package: pos_plant_sim, executable: plant_node,
            params_file: [config/plant.yaml, config/plant_loaded.yaml]}
    controller: {package: pos_controller, executable: controller_node,
                 params_file: config/controller_pid.yaml}
    trajectory: {package: pos_trajectory, executable: trajectory_node,
                 params_file: config/trajectory_circle.yaml}
    recorder: {package: pos_recording, executable: recorder_node,
               params_file: config/recorder.yaml}
