# Inclined ellipse of Eq. 39 (pos_trajectory/trajectory_node): theta_x = R sin(2 pi f t),
# theta_y = R cos(2 pi f t + phi), R = 600 urad, f = 1 Hz, phi = pi/5.
/**/trajectory:
  ros__parameters:
    shape: ellipse
    amplitude_urad: 600.0
    frequency_hz: 1.0
    phase_y_rad: 0.6283185307179586
