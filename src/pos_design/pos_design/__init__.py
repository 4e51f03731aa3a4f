"""The structural half of Shao et al. (2020), Section 3, ROS-free."""
