"""The real-time core (ROS-free): the loop on the wall clock, behind a hardware seam.

- :mod:`pos_realtime.clock` — CLOCK_MONOTONIC and the deadline wait in compiled code;
- :mod:`pos_realtime.seam` — the stage as the loop sees it, and the simulated stage;
- :mod:`pos_realtime.loop` — the paced block loop, compiled, without the GIL;
- :mod:`pos_realtime.remote_stage` — the remote stage over UDP on the loopback, its process
  (``remote_stage``) and its client;
- :mod:`pos_realtime.deadline` — deadline statistics of a paced run.
"""
