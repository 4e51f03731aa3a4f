"""Errors of the orchestrator (an invalid experiment file is
:class:`pos_simulation.errors.ExperimentConfigError`)."""

__all__ = ['ExperimentFailed']


class ExperimentFailed(RuntimeError):
    """A run stopped before its end (a node died or stalled); the message names the node."""
