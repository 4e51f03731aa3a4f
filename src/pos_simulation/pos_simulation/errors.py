"""Errors of the ROS-free loop."""

from pos_common.errors import ConfigError

__all__ = ['ExperimentConfigError']


class ExperimentConfigError(ConfigError):
    """The experiment file is invalid."""
