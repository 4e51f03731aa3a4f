"""Error classes shared by every package of the suite (ROS-free)."""

__all__ = ['ConfigError', 'LockstepError']


class ConfigError(ValueError):
    """A parameter or configuration value is invalid.

    The message is one line naming the thing, the value and what is allowed; node entry
    points print it and exit with status 2.
    """


class LockstepError(RuntimeError):
    """The lockstep protocol was broken (a step arrived out of order, a peer vanished)."""
