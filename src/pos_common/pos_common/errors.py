"""Error classes shared by every package of the suite (ROS-free)."""

__all__ = ['ConfigError', 'LockstepError']


_LINE_BREAKS = {ord(c): repr(c)[1:-1] for c in '\n\r\x0b\x0c\x1c\x1d\x1e\x85\u2028\u2029'}
"""Every character ``str.splitlines`` breaks at, to its escape (``\\n``)."""


class ConfigError(ValueError):
    """A parameter or configuration value is invalid.

    The message is one line naming the thing, the value and what is allowed; node entry
    points print it and exit with status 2. One line whatever it quotes: a line break in
    it (a YAML key or value may hold one) is shown escaped, as ``\\n``.
    """

    def __init__(self, message: str = ''):
        super().__init__(str(message).translate(_LINE_BREAKS))


class LockstepError(RuntimeError):
    """The lockstep protocol was broken (a step arrived out of order, a peer vanished)."""
