"""Errors of the analysis (ROS-free)."""

from pos_common.errors import ConfigError

__all__ = ['AnalysisConfigError']


class AnalysisConfigError(ConfigError):
    """A metric selection or setting is invalid; the message names the file and key."""
