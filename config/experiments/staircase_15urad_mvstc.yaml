# The paper's resolution test, 8 stairs of 15 urad on both axes, with MVSTC.
experiment:
  name: staircase_15urad_mvstc
  duration_s: 0.9
  sample_period_s: 1.0e-4
  seed: 1
  output_dir: runs
  stall_timeout_s: 10.0
  report_window_s: [0.0, 0.9]
  metrics: {tracking: {}, staircase: {}}
  nodes:
    plant: {package: pos_plant_sim, executable: plant_node,
            params_file: config/plant.yaml}
    controller: {package: pos_controller, executable: controller_node,
                 params_file: [config/controller_pid.yaml,
                              config/controller_mvstc.yaml]}
    trajectory: {package: pos_trajectory, executable: trajectory_node,
                 params_file: config/trajectory_staircase.yaml}
    recorder: {package: pos_recording, executable: recorder_node,
               params_file: config/recorder.yaml}
