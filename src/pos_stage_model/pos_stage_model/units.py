"""Unit conversions used across the suite (ROS-free). SI on the wire; µrad in reports."""

__all__ = ['URAD']

URAD = 1e-6
"""One microradian [rad]."""
