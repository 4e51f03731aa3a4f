"""Simulator of the piezo-driven orientation stage (ROS-free core and the plant node)."""
