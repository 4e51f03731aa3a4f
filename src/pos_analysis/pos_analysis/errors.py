"""Errors of the analysis (ROS-free)."""

from pos_common.errors import ConfigError

__all__ = ['AnalysisConfigError', 'IdentificationError']


class AnalysisConfigError(ConfigError):
    """A metric selection or setting is invalid; the message names the file and key."""


class IdentificationError(ConfigError):
    """A recording cannot identify the stage; the message names the path or the recording and
    what is missing."""
