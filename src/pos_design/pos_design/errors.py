"""Errors of the structural-design package."""

__all__ = ['DesignInputError', 'DesignDataError']


class DesignInputError(ValueError):
    """A dimension, density or load was asked for outside what the model takes; the message
    names it, its value and what is allowed."""


class DesignDataError(ValueError):
    """A data file is missing a field, or regenerated data disagree with it; the message says
    which."""
