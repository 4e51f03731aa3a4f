"""Live parameter changes as part of the record (ROS-free).

A change accepted while running (``ros2 param set``, the SetParameters services) applies
from the next step the controller answers. The controller records it as a
``parameter_change`` event at that step, with the text :func:`change_text` writes. ``rerun``
reads those events back (:func:`parse_change_text`) and gives the new run's controller the
schedule ``retune_schedule`` (entries :func:`schedule_entry`, ``'STEP NAME:=VALUE'``, the
value in YAML), which the controller applies at the same steps, through the same path as a
live request, so the re-run equals the run bit for bit.
"""

import re
from typing import Any, List, Optional, Sequence, Tuple

import yaml

from pos_common.errors import ConfigError
from pos_common.param_spec import check_value

__all__ = ['PARAMETER_CHANGE', 'REFUSED_SET', 'change_text', 'refusal_text', 'spec_refusals',
           'parse_change_text', 'schedule_entry', 'parse_schedule', 'checked_schedule']

PARAMETER_CHANGE = 'parameter_change'
"""The event code of an accepted live change."""

REFUSED_SET = 'parameter_set'
"""The kind, among a node's refused inputs (``input_rejected`` events, rate-limited like
every refused input), of a live set refused while running: a value out of its spec, or a
change the law refuses."""

_CHANGE = re.compile(r'^(?P<name>[A-Za-z_][\w.]*): (?P<old>.*) -> (?P<new>.*)$')
_ENTRY = re.compile(r'^\s*(?P<step>\d+)\s+(?P<name>[A-Za-z_][\w.]*):=(?P<value>.*)$')


def _yaml(value: Any) -> str:
    """``value`` as one line of YAML flow style (floats keep every digit: repr)."""
    return yaml.safe_dump(value, default_flow_style=True, width=10**6).strip().removesuffix(
        '\n...').strip()


def change_text(name: str, old: Any, new: Any) -> str:
    """The event text of a change: ``'mvstc.rho: 10.0 -> 5.0'`` (values in YAML)."""
    return f'{name}: {_yaml(old)} -> {_yaml(new)}'


def refusal_text(name: str, value: Any, reason: str) -> str:
    """The event text of a refused live set: ``'a live set mvstc.rho := -1.0 was refused:
    ...'`` (the value in YAML)."""
    return f'a live set {name} := {_yaml(value)} was refused: {reason}'


def spec_refusals(parameters, specs, prefix: str = '') -> List[Tuple[str, Any, str]]:
    """(name, value, reason) of each of ``parameters`` (rclpy Parameters) named
    ``<prefix><name of specs>`` that is read-only or whose value its spec refuses. A node
    calls it from its pre-set callback, which rclpy runs before its own descriptor check: a
    value out of range (or any set of a read-only parameter) never reaches the node's on-set
    callback, yet the refusal is part of the record."""
    refused = []
    for parameter in parameters:
        name = parameter.name.removeprefix(prefix) if parameter.name.startswith(prefix) \
            else None
        spec = specs.by_name.get(name) if name is not None else None
        if spec is None:
            continue
        if spec.read_only:
            refused.append((name, parameter.value, 'read-only: it is set at the start only'))
            continue
        try:
            check_value(spec, parameter.value)
        except ConfigError as error:
            refused.append((name, parameter.value, str(error)))
    return refused


def parse_change_text(text: str) -> Optional[Tuple[str, Any]]:
    """(name, new value) of a :func:`change_text` line; None for any other text."""
    match = _CHANGE.match(text)
    if match is None:
        return None
    try:
        return match['name'], yaml.safe_load(match['new'])
    except yaml.YAMLError:
        return None


def schedule_entry(step: int, name: str, value: Any) -> str:
    """``'4000 mvstc.rho:=5.0'``: set ``name`` to ``value`` before answering ``step``."""
    return f'{int(step)} {name}:={_yaml(value)}'


def parse_schedule(entries: Sequence[str]) -> List[Tuple[int, str, Any]]:
    """(step, name, value) of each non-empty entry, in step order (stable).

    Raises
    ------
    ConfigError
        An entry is not ``'STEP NAME:=VALUE'``.
    """
    changes = []
    for entry in entries:
        if not entry.strip():
            continue
        match = _ENTRY.match(entry)
        value = None
        if match is not None:
            try:
                value = yaml.safe_load(match['value'])
            except yaml.YAMLError:
                match = None
        if match is None:
            raise ConfigError(f"parameter 'retune_schedule' entry {entry!r}: expected "
                              "'STEP NAME:=VALUE', e.g. '4000 mvstc.rho:=5.0'")
        changes.append((int(match['step']), match['name'], value))
    return sorted(changes, key=lambda change: change[0])


def checked_schedule(entries: Sequence[str], specs,
                     prefix: str = '') -> List[Tuple[int, str, Any]]:
    """The parsed ``<prefix>retune_schedule``: every name a parameter of ``specs`` (a
    :class:`~pos_common.param_spec.SpecTable`) that can change while running, every value
    allowed.

    Raises
    ------
    ConfigError
        One line naming the entry's step, the name and what is wrong.
    """
    schedule = parse_schedule(entries)
    for step, name, value in schedule:
        spec = specs.by_name.get(name)
        if spec is None or spec.read_only:
            raise ConfigError(f"parameter '{prefix}retune_schedule' entry for step {step}: "
                              f'{name!r} is not a parameter that can change while running')
        check_value(spec, value)
    return schedule
