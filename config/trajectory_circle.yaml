# Circle of Eq. 38 (pos_trajectory/trajectory_node): theta_x = R sin(2 pi f t),
# theta_y = R cos(2 pi f t), R = 600 urad, f = 1 Hz.
/**/trajectory:
  ros__parameters:
    shape: circle
    amplitude_urad: 600.0
    frequency_hz: 1.0
    chunk_steps: 1000         # samples per ReferenceChunk
    lookahead_steps: 5000     # how far ahead of the plant to publish
