"""The suite's process environment: DDS discovery stays on this host by default.

Without ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` Fast DDS multicasts discovery out of every
network interface. rcl reads the variable when the context is initialised, so
:func:`apply_suite_environment` must run before ``rclpy.init()``; every entry point of the
suite calls it, and :func:`child_environment` gives the same default to processes the suite
starts. A value the user set explicitly is kept.
"""

import os
from typing import Mapping, MutableMapping, Optional

__all__ = ['SUITE_ENVIRONMENT_DEFAULTS', 'apply_suite_environment', 'child_environment']

SUITE_ENVIRONMENT_DEFAULTS = {
    'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
}


def apply_suite_environment(environ: Optional[MutableMapping[str, str]] = None) -> None:
    """Set the suite's defaults in ``environ`` (``os.environ`` by default) where unset."""
    target = os.environ if environ is None else environ
    for key, value in SUITE_ENVIRONMENT_DEFAULTS.items():
        if not target.get(key):
            target[key] = value


def child_environment(base: Optional[Mapping[str, str]] = None,
                      **overrides: str) -> dict:
    """Return an environment for a child process: ``base`` + suite defaults + overrides."""
    env = dict(os.environ if base is None else base)
    apply_suite_environment(env)
    # A Python child must show its logs as they happen, not when its buffer fills.
    env.setdefault('PYTHONUNBUFFERED', '1')
    env.update(overrides)
    return env

