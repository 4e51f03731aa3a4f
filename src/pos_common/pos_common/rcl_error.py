"""rclpy's error for a refusal by rcl or the middleware, imported in this one place.

rclpy raises ``RCLError`` (a RuntimeError) when rcl refuses: a publish the middleware did
not take ("cannot publish data": a full keep-all history), arguments ``rclpy.init`` cannot
parse, a node rcl cannot create. rclpy does not export it (``rclpy.exceptions`` lacks it);
it is a class of rclpy's C extension, which rclpy's own modules take from its
implementation singleton, as here.
"""

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

__all__ = ['RCLError']

RCLError = _rclpy.RCLError
