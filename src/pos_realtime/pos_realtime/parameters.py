"""The loop node's parameters (ROS-free): the controller's and the plant's, and the loop's own.

The loop node runs the law and the simulated stage in one process, so it takes both nodes'
parameters, from their one home (:mod:`pos_controller.parameters`,
:mod:`pos_plant_sim.parameters`), under the prefixes ``controller.`` and ``plant.``
(``controller.mvstc.rho``, ``plant.hysteresis_model``): the two share names
(``u_limit_v``, ``chunk_steps``), and each keeps its meaning. The orchestrator reads the
experiment's controller and plant params files with those tables and gives the loop node
the values with the prefixes (:func:`prefixed_values`). The loop's own parameters follow.
"""

import math
from dataclasses import replace
from typing import Any, Dict, Mapping, Union

from pos_common.errors import ConfigError
from pos_common.param_spec import ParamSpec, SpecTable
from pos_controller.parameters import PARAMETERS as CONTROLLER_PARAMETERS
from pos_plant_sim.parameters import PARAMETERS as PLANT_PARAMETERS

__all__ = ['PARAMETERS', 'LOOP_PARAMETERS', 'NODE_NAME', 'CONTROLLER_PREFIX', 'PLANT_PREFIX',
           'parse_pace', 'prefixed_values', 'section_values', 'DEFAULT_MAX_MISSED_IN_ROW']

NODE_NAME = 'loop'
CONTROLLER_PREFIX = 'controller.'
PLANT_PREFIX = 'plant.'
DEFAULT_MAX_MISSED_IN_ROW = 1000
"""Missed steps in a row that trip the safety step: 0.1 s at 10 kHz. A 1.4 ms VM stall is 14
periods and must not end a run; on this shared 2-core VM the empty loop (the wait alone)
has runs of 79-1,001 missed steps at 10 kHz under the other agents' load (docs/realtime.md),
so a limit below about 1,000 would end normal runs for the machine's stalls, not the
loop's."""

LOOP_PARAMETERS = SpecTable((
    ParamSpec('pace', 'realtime',
              "Pace of the loop: 'realtime' (Ts of wall time per step), 'max' (no waiting), "
              "or a factor > 0 as text ('0.1': ten times slower than real time)"),
    ParamSpec('block_steps', 1000,
              'Steps per compiled block (run without the GIL); parameter changes, events '
              'and sample blocks are taken between blocks [-]', 1, 1_000_000),
    ParamSpec('cpu_affinity', -1,
              "CPU the loop's thread is pinned to (os.sched_setaffinity); -1 = not pinned",
              -1, 4095),
    ParamSpec('reference_hold_s', 0.05,
              'The reference ran dry (the trajectory gone or late): the last setpoint is '
              'held this long, then the safety step trips (reference_watchdog) [s]',
              0.0, 60.0),
    ParamSpec('max_missed_in_row', DEFAULT_MAX_MISSED_IN_ROW,
              'More missed steps than this in a row trip the safety step '
              '(missed_deadlines); 0 = off [-]', 0, 2**62),
    ParamSpec('start_timeout_s', 30.0, 'Wall time allowed for the start handshake [s]',
              0.1, 3600.0),
    ParamSpec('fault_injection.stall_at_step', -1,
              'Fault injection (tests): before this step the loop thread stalls for '
              'fault_injection.stall_s, so the steps due meanwhile are late; -1 = never [-]',
              -1, 2**62),
    ParamSpec('fault_injection.stall_s', 0.0,
              'Fault injection (tests): how long the stall lasts [s]', 0.0, 60.0),
))
"""The loop's own parameters."""

PARAMETERS = SpecTable((
    *(replace(spec, name=CONTROLLER_PREFIX + spec.name) for spec in CONTROLLER_PARAMETERS),
    *(replace(spec, name=PLANT_PREFIX + spec.name) for spec in PLANT_PARAMETERS),
    *LOOP_PARAMETERS,
))
"""Every parameter the loop node declares."""


def parse_pace(text: Union[str, float, int]) -> Union[float, str]:
    """'realtime' → 1.0, 'max' → 'max', a number (or its text) > 0 → that factor.

    Raises
    ------
    ConfigError
        Anything else (one line naming the value and what is allowed).
    """
    if text == 'realtime':
        return 1.0
    if text == 'max':
        return 'max'
    try:
        value = float(text) if not isinstance(text, bool) else math.nan
    except (TypeError, ValueError):
        value = math.nan
    if not 0 < value < math.inf:
        raise ConfigError(f"pace = {text!r}: allowed 'realtime', 'max' or a factor > 0 "
                          '(0.1: ten times slower than real time)')
    return value


def prefixed_values(prefix: str, values: Mapping[str, Any]) -> Dict[str, Any]:
    """``values`` with ``prefix`` before each name (the loop node's names)."""
    return {prefix + name: value for name, value in values.items()}


def section_values(prefix: str, values: Mapping[str, Any]) -> Dict[str, Any]:
    """The values of names starting with ``prefix``, the prefix taken off."""
    return {name[len(prefix):]: value for name, value in values.items()
            if name.startswith(prefix)}
