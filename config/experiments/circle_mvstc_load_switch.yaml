# The circle with the antenna mounted during the run, at t = 2 s (tilt and rate continuous):
# the adaptation has to follow a 65x smaller B0 and an 8x lower resonance.
experiment:
  name: circle_mvstc_load_switch
  duration_s: 4.0
  sample_period_s: 1.0e-4
  seed: 1
  output_dir: runs
  stall_timeout_s: 10.0
  report_window_s: [3.0, 4.0]
  metrics: {tracking: {}}
  nodes:
    plant: {package: pos_plant_sim, executable: plant_node,
            params_file: config/plant.yaml,
            parameters: {antenna_load_at_s: 2.0}}
    controller: {package: pos_controller, executable: controller_node,
                 params_file: [config/controller_pid.yaml,
                              config/controller_mvstc.yaml]}
    trajectory: {package: pos_trajectory, executable: trajectory_node,
                 params_file: config/trajectory_circle.yaml}
    recorder: {package: pos_recording, executable: recorder_node,
               params_file: config/recorder.yaml}
