"""Errors of the recordings (ROS-free)."""

from pos_common.errors import ConfigError

__all__ = ['BagError', 'BagWriteError', 'RecordingConfigError']


class BagError(ValueError):
    """A recording cannot be written or read; the message names the file."""


class BagWriteError(BagError):
    """The recording could not be written (disk full, a file-size limit, an I/O error); the
    bag has been closed validly up to what was written."""


class RecordingConfigError(ConfigError):
    """A recorder or replay setting is invalid."""
