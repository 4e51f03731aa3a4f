"""Errors of the experiment tools."""

from pos_common.errors import ConfigError

__all__ = ['ExperimentConfigError', 'ExperimentFailed']


class ExperimentConfigError(ConfigError):
    """The experiment file is invalid."""


class ExperimentFailed(RuntimeError):
    """A run stopped before its end (a node died or stalled); the message names the node."""
