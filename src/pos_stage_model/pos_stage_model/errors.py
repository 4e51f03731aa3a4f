"""Errors of the stage model (ROS-free, below every other package of the suite)."""

__all__ = ['StageModelError']


class StageModelError(ValueError):
    """A model was asked for with a setting it cannot take; the message names it."""
