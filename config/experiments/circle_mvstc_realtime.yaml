# The paper's circle (Eq. 38, 4 s) with MVSTC on the default stage, in the real-time mode:
# law and stage in one process (pos_realtime's loop node) at 10 kHz on the wall clock, with
# the trajectory node and the recorder (docs/realtime.md). The numbers equal circle_mvstc's
# bit for bit; the summary adds paced_wall_s and the deadline statistics.
experiment:
  name: circle_mvstc_realtime
  duration_s: 4.0
  sample_period_s: 1.0e-4
  seed: 1
  output_dir: runs
  stall_timeout_s: 10.0
  report_window_s: [1.0, 4.0]
  metrics: {tracking: {}}
  pace: realtime
  nodes:
    plant: {package: pos_plant_sim, executable: plant_node,
            params_file: config/plant.yaml}
    controller: {package: pos_controller, executable: controller_node,
                 params_file: [config/controller_pid.yaml,
                              config/controller_mvstc.yaml]}
    trajectory: {package: pos_trajectory, executable: trajectory_node,
                 params_file: config/trajectory_circle.yaml}
    recorder: {package: pos_recording, executable: recorder_node,
               params_file: config/recorder.yaml}
