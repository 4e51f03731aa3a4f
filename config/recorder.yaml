# MCAP recorder (pos_recording/recorder_node). The orchestrator sets bag_path per run.
/**/recorder:
  ros__parameters:
    chunk_size_bytes: 262144
    compression: none            # or zstd
    max_bagfile_size_bytes: 0    # > 0: split the bag into files of about this size
    max_bagfile_duration_s: 0.0  # > 0: split the bag into files of this much log time
    status_period_s: 0.2
