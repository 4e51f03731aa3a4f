"""The loop node's parameters (ROS-free): the controller's and the plant's, and the loop's own.

The loop node runs the law and the simulated stage in one process, so it takes both nodes'
parameters, from their one home (:mod:`pos_controller.parameters`,
:mod:`pos_plant_sim.parameters`), under the prefixes ``controller.`` and ``plant.``
(``controller.mvstc.rho``, ``plant.hysteresis_model``): the two share names
(``u_limit_v``, ``chunk_steps``), and each keeps its meaning. The orchestrator reads the
experiment's controller and plant params files with those tables and gives the loop node
the values with the prefixes (:func:`prefixed_values`). The loop's own parameters follow:
the pace, the blocks, the watchdogs, and the stage — ``stage`` 'simulated' (the plant in
this process) or 'remote' (the ``remote_stage`` process over UDP on the loopback:
``remote.*`` are the loop's end of the link and its watchdog; ``remote.stage.*`` the stage
process's own options, which the orchestrator gives it on its command line:
:class:`pos_realtime.remote_stage.StageOptions`, their one home).
"""

import math
from dataclasses import replace
from typing import Any, Dict, Mapping, Union

from pos_common.errors import ConfigError
from pos_common.param_spec import ParamSpec, SpecTable
from pos_controller.parameters import PARAMETERS as CONTROLLER_PARAMETERS
from pos_plant_sim.parameters import PARAMETERS as PLANT_PARAMETERS
from pos_realtime.remote_stage import StageOptions

__all__ = ['PARAMETERS', 'LOOP_PARAMETERS', 'NODE_NAME', 'CONTROLLER_PREFIX', 'PLANT_PREFIX',
           'parse_pace', 'prefixed_values', 'section_values', 'DEFAULT_MAX_MISSED_IN_ROW',
           'STAGE_PREFIX', 'STAGE_KINDS', 'stage_options', 'DEFAULT_STAGE_LINK_TIMEOUT_S',
           'DEFAULT_TIMEOUT_S', 'DEFAULT_MAX_LOSS_FRACTION', 'DEFAULT_LOSS_WINDOW_STEPS']

NODE_NAME = 'loop'
CONTROLLER_PREFIX = 'controller.'
PLANT_PREFIX = 'plant.'
DEFAULT_MAX_MISSED_IN_ROW = 1000
"""Missed steps in a row that trip the safety step: 0.1 s at 10 kHz. A 1.4 ms VM stall is 14
periods and must not end a run; on this shared 2-core VM the empty loop (the wait alone)
has runs of 79-1,001 missed steps at 10 kHz under the other agents' load (docs/realtime.md),
so a limit below about 1,000 would end normal runs for the machine's stalls, not the
loop's."""

DEFAULT_TIMEOUT_S = 0.02
"""The loop's link watchdog (:mod:`pos_realtime.remote_link`): no sample this long after a
step's deadline, the link is lost [s]. 200 periods at 10 kHz: the stage's process preempted
for a few ms on this shared VM (docs/realtime.md) must not end a run; a dead stage is
noticed within it."""
DEFAULT_MAX_LOSS_FRACTION = 0.01
"""More than this fraction of the commands of a window lost: the link is lost. The
loopback loses none; a link that loses 1 % (10 commands in 0.1 s) is broken."""
DEFAULT_LOSS_WINDOW_STEPS = 1000
"""The window the lost commands are counted over [steps] (0.1 s at 10 kHz)."""

STAGE_PREFIX = 'remote.stage.'
STAGE_KINDS = ('simulated', 'remote')
DEFAULT_STAGE_LINK_TIMEOUT_S = 0.05
"""The remote stage's own link watchdog behind the loop node [s]: longer than the loop's
(``remote.timeout_s``), so that the loop notices a lost link first and ramps the drive
itself; 500 periods, since the loop thread takes the GIL between blocks and a stall of the
loop node's process (a few ms on this shared VM) must not latch the stage at 0 V."""
_STAGE_OPTIONS = StageOptions()
_STAGE_SPECS = (
    ParamSpec(STAGE_PREFIX + 'link_timeout_s', DEFAULT_STAGE_LINK_TIMEOUT_S,
              "The remote stage's own watchdog: no command this long → it ramps its drive to "
              '0 V and latches there [s]', 1e-4, 60.0),
    ParamSpec(STAGE_PREFIX + 'ramp_v_per_s', _STAGE_OPTIONS.ramp_v_per_s,
              "The remote stage's own ramp to 0 V (its watchdog, its stop) [V/s]",
              1e-3, 1e6),
    ParamSpec(STAGE_PREFIX + 'delay_ms', _STAGE_OPTIONS.delay_ms,
              "Fault injection (tests): the stage's samples of remote.stage.delay_steps "
              'steps from remote.stage.delay_at_step on are delayed this long [ms]',
              0.0, 9999.0),
    ParamSpec(STAGE_PREFIX + 'delay_at_step', _STAGE_OPTIONS.delay_at_step,
              'Fault injection (tests): the first delayed sample [step]', 0, 2**62),
    ParamSpec(STAGE_PREFIX + 'delay_steps', _STAGE_OPTIONS.delay_steps,
              'Fault injection (tests): samples delayed [-]', 0, 2**62),
    ParamSpec(STAGE_PREFIX + 'drop_fraction', _STAGE_OPTIONS.drop_fraction,
              'Fault injection (tests): the fraction of commands the stage drops (a seeded '
              'draw per command) [-]', 0.0, 1.0),
    ParamSpec(STAGE_PREFIX + 'fault_seed', _STAGE_OPTIONS.fault_seed,
              "Fault injection (tests): the drop draw's seed [-]", 0, 2**62),
    ParamSpec(STAGE_PREFIX + 'realtime_priority', _STAGE_OPTIONS.realtime_priority,
              "SCHED_FIFO priority of the remote stage's clock (1-99; as the loop's "
              'realtime_priority, which on a machine of few cores starves a stage on the '
              'normal scheduler); 0 = the normal scheduler', 0, 99),
    ParamSpec(STAGE_PREFIX + 'die_at_step', _STAGE_OPTIONS.die_at_step,
              'Fault injection (tests): the stage process ends abruptly at this step of its '
              'clock, as a crash would; -1 = never [-]', -1, 2**62),
)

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
    ParamSpec('realtime_priority', 0,
              "SCHED_FIFO priority of the loop's thread (1-99, as ros2_control's "
              "controller manager asks for; needs CAP_SYS_NICE, else a warning and the "
              "loop runs as started); 0 = the normal scheduler", 0, 99),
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
    ParamSpec('stage', 'simulated',
              "The stage: 'simulated' (the plant in this process) or 'remote' (the "
              'remote_stage process over UDP on 127.0.0.1, on its own clock at the pace; not '
              "at pace 'max')", choices=STAGE_KINDS),
    ParamSpec('remote.host', '127.0.0.1', "The remote stage's address (loopback only)"),
    ParamSpec('remote.port', 0, "The remote stage's UDP port (the orchestrator sets it to "
              "the port the stage it starts listens on); 0 = none [-]", 0, 65535),
    ParamSpec('remote.timeout_s', DEFAULT_TIMEOUT_S,
              "No sample from the remote stage this long after a step's deadline: the "
              'safety step trips (link_loss) [s]', 1e-4, 60.0),
    ParamSpec('remote.max_loss_fraction', DEFAULT_MAX_LOSS_FRACTION,
              'More than this fraction of the commands of a window not reaching the stage: '
              'the safety step trips (link_loss) [-]', 0.0, 1.0),
    ParamSpec('remote.loss_window_steps', DEFAULT_LOSS_WINDOW_STEPS,
              'The window the lost commands are counted over [steps]', 1, 2**62),
    *_STAGE_SPECS,
    ParamSpec('bench.empty_loop', False,
              'Benchmark (tools/bench_realtime.py): the loop runs the deadline wait and the '
              'stamps alone (pos_realtime.loop.paced_empty: no law, no stage) and publishes '
              'its blocks as usual (zeros but the deadline fields): the limit a loop with work '
              'is measured against, under the same load'),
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


def stage_options(values: Mapping[str, Any], period_s: float) -> StageOptions:
    """The remote stage's options of the loop node's values (``remote.stage.*``, and its
    ``pace``) at Ts = ``period_s`` [s], run until stopped.

    Raises
    ------
    ConfigError
        Pace max (the stage keeps a clock), or a value the stage refuses (one line naming
        it).
    """
    pace = parse_pace(values['pace'])
    if pace == 'max':
        raise ConfigError("parameter 'stage' = 'remote': runs at a pace ('realtime' or a "
                          "factor), not 'max' (the stage keeps its own clock)")
    return StageOptions(period_s=period_s, pace=pace, **section_values(STAGE_PREFIX, values))
