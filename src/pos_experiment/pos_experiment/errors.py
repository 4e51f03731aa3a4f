"""Errors of the experiment tools."""

from pos_common.errors import ConfigError

__all__ = ['ExperimentConfigError', 'BagError', 'ExperimentFailed']


class ExperimentConfigError(ConfigError):
    """The experiment file is invalid."""


class BagError(ValueError):
    """A recording cannot be written or read; the message names the file."""


class ExperimentFailed(RuntimeError):
    """A run stopped before its end (a node died or stalled); the message names the node."""
