"""Errors of the recordings (ROS-free)."""

from pos_common.errors import ConfigError

__all__ = ['BagError', 'RecordingConfigError']


class BagError(ValueError):
    """A recording cannot be written or read; the message names the file."""


class RecordingConfigError(ConfigError):
    """A recorder or replay setting is invalid."""
