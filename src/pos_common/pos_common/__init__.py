"""Shared ROS 2 plumbing of the POS suite.

The package root imports nothing from rclpy, so ROS-free cores may use
:mod:`pos_common.errors` and :mod:`pos_common.env`; the ROS modules (``qos``, ``params``,
``node_main``, ``lockstep``, ``publishing``) import rclpy themselves.
"""
