"""Recordings of the POS suite — rosbag2 for the suite.

- :mod:`pos_recording.bag` — the rosbag2-style MCAP bag format: writer, reader, split files
  (ROS-free);
- :mod:`pos_recording.msgdefs` — message definitions and RIHS01 hashes of installed
  interfaces (ROS-free);
- :mod:`pos_recording.replay` — what a replay plays and when (ROS-free);
- :mod:`pos_recording.recorder_parameters`, :mod:`pos_recording.replay_parameters` — the
  nodes' parameter tables (ROS-free);
- :mod:`pos_recording.recorder_node`, :mod:`pos_recording.replay_node` — the nodes, with
  :mod:`pos_recording.ros_interfaces` for what they share on the ROS side.
"""
