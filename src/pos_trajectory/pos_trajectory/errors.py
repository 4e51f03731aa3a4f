"""Errors of the trajectories."""

from pos_common.errors import ConfigError

__all__ = ['TrajectoryConfigError']


class TrajectoryConfigError(ConfigError):
    """A trajectory setting is invalid or the trajectory leaves the stage's range."""
