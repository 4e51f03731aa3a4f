# The paper's inclined ellipse (Eq. 39, 4 s) with the independent PID baseline.
experiment:
  name: ellipse_pid
  duration_s: 4.0
  sample_period_s: 1.0e-4
  seed: 1
  output_dir: runs
  stall_timeout_s: 10.0
  report_window_s: [1.0, 4.0]
  metrics: {tracking: {}}
  nodes:
    plant: {package: pos_plant_sim, executable: plant_node,
            params_file: config/plant.yaml}
    controller: {package: pos_controller, executable: controller_node,
                 params_file: config/controller_pid.yaml}
    trajectory: {package: pos_trajectory, executable: trajectory_node,
                 params_file: config/trajectory_ellipse.yaml}
    recorder: {package: pos_recording, executable: recorder_node,
               params_file: config/recorder.yaml}
