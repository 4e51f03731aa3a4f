# MCAP recorder (pos_experiment/recorder_node). The orchestrator sets bag_path per run.
recorder:
  ros__parameters:
    chunk_size_bytes: 262144
    compression: none
    status_period_s: 0.2
