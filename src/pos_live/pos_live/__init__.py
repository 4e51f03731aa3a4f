"""The live view of a run in Foxglove, and recordings in the same picture.

- :mod:`pos_live.channels` — the channels (names, schemas) and the message builder, defined
  once for the bridge and the export (ROS-free);
- :mod:`pos_live.live_bridge_node` — the live bridge node (``ros2 run pos_live live_bridge``):
  the Foxglove WebSocket protocol through foxglove-sdk;
- :mod:`pos_live.export` — ``export_foxglove BAG --output FILE`` (ROS-free);
- :mod:`pos_live.layout` — the shipped layout, built with ``foxglove.layouts`` (ROS-free).
"""
