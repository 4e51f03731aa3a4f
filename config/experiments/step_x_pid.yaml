# A 200 urad step on x at t = 10 ms with PID, shaped as for MVSTC (2 ms raised-cosine rise):
# 3 % settling time, overshoot, on-target time and the cross-axis response of y (the paper
# reports 26 ms for MVSTC on hardware).
experiment:
  name: step_x_pid
  duration_s: 0.3
  sample_period_s: 1.0e-4
  seed: 1
  output_dir: runs
  stall_timeout_s: 10.0
  report_window_s: [0.2, 0.3]     # steady state after the step
  metrics: {tracking: {}, step_response: {}}
  nodes:
    plant: {package: pos_plant_sim, executable: plant_node,
            params_file: config/plant.yaml}
    controller: {package: pos_controller, executable: controller_node,
                 params_file: config/controller_pid.yaml}
    trajectory: {package: pos_trajectory, executable: trajectory_node,
                 params_file: config/trajectory_step.yaml,
                 parameters: {axis: x, step_rise_s: 0.002}}
    recorder: {package: pos_recording, executable: recorder_node,
               params_file: config/recorder.yaml}
