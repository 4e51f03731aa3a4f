"""Errors of the plant simulator."""

from pos_common.errors import ConfigError

__all__ = ['StageConfigError']


class StageConfigError(ConfigError):
    """A plant, drive-chain or sensor setting is invalid."""
