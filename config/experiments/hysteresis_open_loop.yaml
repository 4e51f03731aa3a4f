# Open-loop quasi-static full-stroke cycle (u = +/-5 V at 2 Hz on x): the hysteresis loop
# of the default stage (Bouc-Wen, calibrated to 13 % at full stroke).
experiment:
  name: hysteresis_open_loop
  duration_s: 1.0
  sample_period_s: 1.0e-4
  seed: 1
  output_dir: runs
  stall_timeout_s: 10.0
  report_window_s: [0.5, 1.0]
  metrics: {hysteresis_loop: {}}
  nodes:
    plant: {package: pos_plant_sim, executable: plant_node,
            params_file: config/plant.yaml}
    controller: {package: pos_controller, executable: controller_node,
                 params_file: config/controller_open_loop.yaml}
    trajectory: {package: pos_trajectory, executable: trajectory_node,
                 params_file: config/trajectory_hysteresis_cycle.yaml}
    recorder: {package: pos_recording, executable: recorder_node,
               params_file: config/recorder.yaml}
