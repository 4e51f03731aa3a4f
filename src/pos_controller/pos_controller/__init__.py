"""Tilt controllers of the POS suite (ROS-free cores and the controller node)."""
