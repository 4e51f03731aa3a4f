# Open-loop identification sweep, 10 Hz - 1 kHz on x then y: the estimated frequency
# response of all four paths against Eq. 27. Hysteresis is off here: the sweep identifies
# the linear dynamics Eq. 27 describes (with hysteresis the 42 mV sweep sees the stacks'
# small-signal gain, about 0.77 of the full-stroke average: see docs/stage.md).
experiment:
  name: chirp_open_loop
  duration_s: 4.0
  sample_period_s: 1.0e-4
  seed: 1
  output_dir: runs
  stall_timeout_s: 10.0
  report_window_s: [0.0, 4.0]
  metrics: {frequency_response: {band_hz: [10.0, 1000.0], exclude_hz: [650.0, 770.0]}}
  nodes:
    plant: {package: pos_plant_sim, executable: plant_node,
            params_file: config/plant.yaml,
            parameters: {hysteresis_model: none}}
    controller: {package: pos_controller, executable: controller_node,
                 params_file: config/controller_open_loop.yaml}
    trajectory: {package: pos_trajectory, executable: trajectory_node,
                 params_file: config/trajectory_chirp.yaml}
    recorder: {package: pos_recording, executable: recorder_node,
               params_file: config/recorder.yaml}
