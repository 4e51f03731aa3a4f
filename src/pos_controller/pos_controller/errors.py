"""Errors of the controllers."""

from pos_common.errors import ConfigError

__all__ = ['ControllerConfigError']


class ControllerConfigError(ConfigError):
    """A controller gain or limit is invalid."""
