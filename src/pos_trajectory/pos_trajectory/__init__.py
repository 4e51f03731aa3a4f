"""Reference trajectories of the POS suite (ROS-free shapes and the trajectory node)."""
