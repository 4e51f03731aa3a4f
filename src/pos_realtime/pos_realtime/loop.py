"""The paced block loop: law and simulated stage on the wall clock, compiled, without the GIL.

Step k: wait for its deadline t0 + k·P (P = Ts / pace; :func:`pos_realtime.clock.wait_until_ns`),
stamp its lateness [ns] (the time its I/O began minus the deadline), then exactly the step of
:func:`pos_simulation.loop_kernels.run_pid` / :func:`~pos_simulation.loop_kernels.run_supervised`
(record the stage's outputs, the law's step, the stage's advance — the drive written), then
its I/O latency [ns] (the drive written minus the I/O begun) and ``missed`` = the drive was
written after the period ended (t0 + (k+1)·P). The deadlines are absolute: a late step does
not shift the next ones. ``pace`` 1.0 is real time, 0.1 ten times slower; ``'max'`` does not
wait (no deadline: lateness and I/O latency 0, never missed). The numbers do not depend on
the pace: a paced run equals :func:`pos_simulation.simulation.simulate` bit for bit
(``test/test_realtime_loop.py``).

The loop runs in blocks of steps, each one compiled call with the GIL released, so other
Python threads (a ROS executor) run meanwhile and cannot delay a step inside a block;
between blocks the caller draws the next block's noise and, after a guard trip or a model
switch (the supervised kernel returns early like ``run_supervised``), runs
``law.report()``.

Each kernel is a thin entry that allocates the step's buffers and a loop compiled without
reference counting (:data:`pos_simulation.loop_kernels.LOOP_OPTIONS`, as the ROS-free loops
are): with it, the views the inlined steps keep cost an incref/decref pair per step; the
supervised loop at pace max ran at 43 x real time with them and 160 x without (the MVSTC
circle on this 2-core VM; PID 239 x and 600 x), the numbers unchanged.
"""

from dataclasses import dataclass
from typing import NamedTuple, Optional, Union

import numpy as np
from numba import njit

from pos_common.message_constants import (HEALTH_OK, SOURCE_MVSTC, SOURCE_OPEN_LOOP,
                                          SOURCE_PID)
from pos_controller import pid, supervisor
from pos_controller.pid import IndependentPid
from pos_controller.safety import CAUSE_MISSED_DEADLINES, SafetyState, default_safety, trip
from pos_controller.supervisor import SupervisedController
from pos_common.samples import COMMAND_COLUMNS, DIAGNOSTIC_HEAD
from pos_plant_sim.kernels import RECORDED_OUTPUTS, noise_rows_left, record_row
from pos_realtime.clock import DEFAULT_SPIN_NS, monotonic_ns, set_timer_slack_ns, wait_until_ns
from pos_realtime.seam import SimulatedStage
from pos_simulation.loop_kernels import LOOP_OPTIONS, drive_step, record_step

__all__ = ['PacedRun', 'run_paced', 'paced_pid', 'paced_supervised', 'paced_empty', 'period_ns',
           'TIMING_T0', 'TIMING_PERIOD', 'TIMING_SPIN', 'TIMING_AVAILABLE', 'TIMING_HELD',
           'TIMING_PUBLISHED', 'TIMING_RING', 'TIMING_ASKED', 'TIMING_STOP', 'TIMING_DONE',
           'TIMING_MAX_IN_ROW', 'TIMING_RUN', 'new_timing', 'PacedRecord', 'new_record',
           'PLANT_COLUMNS', 'COMMAND_COLUMNS', 'kernel_of', 'record_for',
           'after_supervised_block']

TIMING_T0, TIMING_PERIOD, TIMING_SPIN = 0, 1, 2
"""Slots of the kernels' ``timing`` (int64, :func:`new_timing`): t0 [ns] (CLOCK_MONOTONIC),
the period P [ns] (0: pace max, no waiting), the wait's spin margin [ns]."""
(TIMING_AVAILABLE, TIMING_HELD, TIMING_PUBLISHED, TIMING_RING, TIMING_ASKED, TIMING_STOP,
 TIMING_DONE, TIMING_MAX_IN_ROW, TIMING_RUN) = range(3, 12)
"""The slots another thread shares with a running kernel (the loop node's executor; a
kernel then runs until Python is needed, not a block at a time: see :func:`_held_back`):
the reference rows in (0 … AVAILABLE − 1) and those held (below HELD), the steps published
from the record's ring (below PUBLISHED) and its rows (RING), a live change asked (ASKED;
the loop thread clears it), stop (STOP); written by the kernel: the steps done (DONE), the
run of missed steps now (RUN), which trips ``missed_deadlines`` once longer than
MAX_IN_ROW (0: never)."""
_TIMING_SLOTS = 12
_UNLIMITED = 1 << 62
_NOT_STAMPED = np.iinfo(np.int64).min
"""Lateness of a step not run (so a caller can tell a stamped 0 from none)."""


PLANT_COLUMNS = RECORDED_OUTPUTS
"""The plant's outputs a paced step records (:data:`pos_plant_sim.kernels.RECORDED_OUTPUTS`,
the plant node's rows); the stacks' hysteresis state follows them."""
_DIAGNOSTIC_HEAD = sum(width for _, width in DIAGNOSTIC_HEAD)
"""Diagnostics columns before the law's terms (:data:`pos_common.samples.DIAGNOSTIC_HEAD`)."""


class PacedRecord(NamedTuple):
    """What the paced kernels record per step, in rings (row k % rows), as the lockstep
    nodes record it for their sample blocks:

    ``plant`` (rows, 19 + H): :data:`PLANT_COLUMNS` then the hysteresis state (H) of step k
    (before its advance); ``command`` (rows, 5): :data:`COMMAND_COLUMNS`; ``diagnostics``
    (diagnostic rows, 5 + T + E), every ``every[0]``-th step (row (k // every) % rows):
    health, r(k+1) [rad], y(k) [rad], the law's T terms, and E estimates in
    :func:`pos_controller.law.write_estimates`' layout (laws with an estimator)."""

    plant: np.ndarray
    command: np.ndarray
    diagnostics: np.ndarray
    every: np.ndarray


def new_record(rows: int, hysteresis: int, terms: int, estimates: int, every: int,
               diagnostic_rows: Optional[int] = None) -> PacedRecord:
    """A record of ``rows`` steps (a ring), diagnostics every ``every`` steps."""
    plant_width = sum(width for _, width in PLANT_COLUMNS) + hysteresis
    if diagnostic_rows is None:
        diagnostic_rows = -(-rows // every) + 1
    return PacedRecord(np.zeros((rows, plant_width)), np.zeros((rows, 5)),
                       np.zeros((diagnostic_rows, _DIAGNOSTIC_HEAD + terms + estimates)),
                       np.array([every], dtype=np.int64))


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _record_plant(plant, k, record):
    """Step k's plant outputs and hysteresis state into its row (before the advance)."""
    record_row(plant, record.plant[k % record.plant.shape[0]])


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _record_command(k, u_out, saturated, source, record):
    row = record.command[k % record.command.shape[0]]
    row[0], row[1] = u_out[k, 0], u_out[k, 1]
    row[2] = 1.0 if saturated[0] else 0.0
    row[3] = 1.0 if saturated[1] else 0.0
    row[4] = source


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _diagnostics_row(k, health, reference, measured, terms, record):
    """Step k's diagnostics row (health, r(k+1), y(k), terms) if k is a recorded step, with
    the index its estimates start at; else an empty row."""
    every = record.every[0]
    diagnostics = record.diagnostics
    if k % every != 0:
        return diagnostics[0, 0:0]
    row = diagnostics[(k // every) % diagnostics.shape[0]]
    row[0] = health
    row[1], row[2] = reference[k + 1, 0], reference[k + 1, 1]
    row[3], row[4] = measured[k, 0], measured[k, 1]
    for i in range(terms.shape[0]):
        row[_DIAGNOSTIC_HEAD + i] = terms[i]
    return row[_DIAGNOSTIC_HEAD + terms.shape[0]:]


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _supervised_source(counts):
    """DriveCommand.SOURCE_* of the supervised law now (``SupervisedController.source``)."""
    if counts.fallen_back and counts.hold:
        return SOURCE_OPEN_LOOP
    if counts.fallen_back or not counts.selected_mvstc:
        return SOURCE_PID
    return SOURCE_MVSTC


def new_timing(t0_ns: int = 0, period_ns: int = 0, spin_ns: int = 0) -> np.ndarray:
    """A kernel's ``timing`` (the ``TIMING_*`` slots): no bound from the reference or the
    record's ring, no watchdog (what a ROS-free run wants; the loop node sets them)."""
    timing = np.zeros(_TIMING_SLOTS, dtype=np.int64)
    timing[TIMING_T0], timing[TIMING_PERIOD], timing[TIMING_SPIN] = t0_ns, period_ns, spin_ns
    timing[TIMING_AVAILABLE] = timing[TIMING_RING] = _UNLIMITED
    return timing


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _held_back(k, timing):
    """Whether step k must wait for Python (the kernel returns k): its reference r(k + 1)
    is not in (nor held), the record's ring has no row for it that the executor published,
    a live change is asked or the loop is stopped. Checked from the second step of a call
    on (Python has checked the first), so that a kernel runs for as long as nothing needs
    Python: each return to Python and back cost a paced run 110-220 µs (the call's
    unboxing of the states' arrays, their release, the hand-over's Python), and one step
    of the next block was missed after a fifth of them."""
    return (k + 2 > max(timing[TIMING_AVAILABLE], timing[TIMING_HELD])
            or k + 1 - timing[TIMING_PUBLISHED] > timing[TIMING_RING]
            or timing[TIMING_ASKED] != 0 or timing[TIMING_STOP] != 0)


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _missed_too_long(k, timing, missed):
    """The run of missed steps step k ends or carries on (RUN): whether it is longer than
    MAX_IN_ROW (the missed-deadline watchdog, checked every step). The step's record is
    written after it, then DONE (another thread publishes the rows below DONE)."""
    timing[TIMING_RUN] = timing[TIMING_RUN] + 1 if missed[k] else 0
    return 0 < timing[TIMING_MAX_IN_ROW] < timing[TIMING_RUN]


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _begin(k, timing, lateness):
    """Wait for step k's deadline; stamp its lateness [ns]."""
    period = timing[TIMING_PERIOD]
    if period > 0:
        deadline = timing[TIMING_T0] + k * period
        lateness[k] = wait_until_ns(deadline, timing[TIMING_SPIN]) - deadline
    else:
        lateness[k] = 0


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _end(k, timing, lateness, io_latency, missed):
    """Step k's drive is written: its I/O latency [ns] (now minus when its I/O began, the
    deadline plus its lateness), and missed if its period has ended; so missed ⇔ lateness +
    I/O latency > P. Pace max (no deadline): 0 and not missed."""
    period = timing[TIMING_PERIOD]
    if period > 0:
        deadline = timing[TIMING_T0] + k * period
        now = monotonic_ns()
        io_latency[k] = now - deadline - lateness[k]
        missed[k] = now > deadline + period
    else:
        io_latency[k] = 0
        missed[k] = False


@njit(cache=True, nogil=True, error_model='numpy')
def paced_empty(start, stop, timing, lateness, io_latency, missed):
    """Steps ``start`` … ``stop`` − 1 of nothing but the deadline wait and the stamps: the
    limit a loop with work is measured against (the machine's own lateness under its load).
    Returns ``stop``, the step held back (:func:`_held_back`), or the step after the one
    whose run of missed steps became longer than MAX_IN_ROW (it has no safety step to trip:
    the caller trips it)."""
    for k in range(start, stop):
        if k > start and _held_back(k, timing):
            return k
        _begin(k, timing, lateness)
        _end(k, timing, lateness, io_latency, missed)
        too_long = _missed_too_long(k, timing, missed)
        timing[TIMING_DONE] = k + 1
        if too_long and timing[TIMING_RUN] == timing[TIMING_MAX_IN_ROW] + 1:
            return k + 1
    return stop


@njit(cache=True, nogil=True, error_model='numpy')
def paced_pid(start, stop, timing, reference, law_state, truth, measured, u_out, lateness,
              io_latency, missed, plant, safety, record):
    """Steps ``start`` … ``stop`` − 1 of the PID on the plant, paced by ``timing``; truth,
    measured, u_out (steps, 2) (the drive applied, after the safety step), lateness and
    io_latency (steps,) [ns], missed (steps,); ``record`` (:class:`PacedRecord`) what the
    nodes record. Returns ``stop``, the next step's index once the safe ramp is done, or
    the step held back (:func:`_held_back`; or its noise not drawn)."""
    return _paced_pid_loop(start, stop, timing, reference, law_state, truth, measured, u_out,
                           lateness, io_latency, missed, plant, safety, record, np.empty(2),
                           np.empty(2), np.zeros(2, dtype=np.bool_), np.empty(6))


@njit(**LOOP_OPTIONS)
def _paced_pid_loop(start, stop, timing, reference, law_state, truth, measured, u_out,
                    lateness, io_latency, missed, plant, safety, record, u, applied,
                    saturated, terms):
    for k in range(start, stop):
        if k > start and (_held_back(k, timing) or noise_rows_left(plant) < 1):
            return k
        _begin(k, timing, lateness)
        _record_plant(plant, k, record)
        record_step(plant.out, k, truth, measured)
        pid.law_step(reference[k + 1], measured[k], law_state, u, saturated, terms)
        ramp_done = drive_step(k, measured, u, safety, applied, u_out, plant)
        _end(k, timing, lateness, io_latency, missed)
        if _missed_too_long(k, timing, missed):
            trip(safety, CAUSE_MISSED_DEADLINES, k + 1)
        _record_command(k, u_out, saturated, SOURCE_PID, record)
        _diagnostics_row(k, HEALTH_OK, reference, measured, terms, record)
        timing[TIMING_DONE] = k + 1
        if ramp_done:
            return k + 1
    return stop


@njit(cache=True, nogil=True, error_model='numpy')
def paced_supervised(start, stop, timing, reference, law_state, truth, measured, u_out,
                     lateness, io_latency, missed, plant, safety, record):
    """Steps ``start`` … ``stop`` − 1 of MVSTC under its guard, paced by ``timing``. Returns
    early, after a step at which the guard tripped, MVSTC switched models or the safe ramp
    was done, with the next step's index (the caller runs ``law.report()``); the step held
    back (:func:`_held_back`; or its noise not drawn); ``stop`` when it ran to the end."""
    return _paced_supervised_loop(start, stop, timing, reference, law_state, truth, measured,
                                  u_out, lateness, io_latency, missed, plant, safety, record,
                                  np.empty(2), np.empty(2), np.zeros(2, dtype=np.bool_),
                                  np.empty(10))


@njit(**LOOP_OPTIONS)
def _paced_supervised_loop(start, stop, timing, reference, law_state, truth, measured, u_out,
                           lateness, io_latency, missed, plant, safety, record, u, applied,
                           saturated, terms):
    counts = law_state.counts[0]
    for k in range(start, stop):
        if k > start and (_held_back(k, timing) or noise_rows_left(plant) < 1):
            return k
        _begin(k, timing, lateness)
        _record_plant(plant, k, record)
        record_step(plant.out, k, truth, measured)
        supervisor.law_step(reference[k + 1], measured[k], law_state, u, saturated, terms)
        ramp_done = drive_step(k, measured, u, safety, applied, u_out, plant)
        _end(k, timing, lateness, io_latency, missed)
        if _missed_too_long(k, timing, missed):
            trip(safety, CAUSE_MISSED_DEADLINES, k + 1)
        _record_command(k, u_out, saturated, _supervised_source(counts), record)
        estimates = _diagnostics_row(k, counts.health, reference, measured, terms, record)
        if estimates.shape[0] > 0:
            supervisor.fill_estimates(law_state.theta, law_state.covariance,
                                      law_state.prediction_error, estimates)
        if counts.trip_reason != 0 or counts.switched:
            # Not DONE yet: the caller's law.report() records this step's source again
            # (after_supervised_block), and the executor publishes the rows below DONE.
            return k + 1
        timing[TIMING_DONE] = k + 1
        if ramp_done:
            return k + 1
    return stop


@dataclass
class PacedRun:
    """A paced run's per-step record: truth, measured [rad], u [V] (steps, 2); lateness
    and I/O latency [ns] and missed (steps,); t0 [ns] (CLOCK_MONOTONIC, step 0's deadline),
    the period P [ns] (0: pace max) and ``wall_s``, t0 to the end of the last step [s]."""

    truth: np.ndarray
    measured: np.ndarray
    u: np.ndarray
    lateness_ns: np.ndarray
    io_latency_ns: np.ndarray
    missed: np.ndarray
    t0_ns: int
    period_ns: int
    wall_s: float


_NEVER = 2 ** 62
"""A diagnostics period no run reaches (only step 0 is recorded)."""


def kernel_of(law):
    """(the paced kernel, whether it is the supervised one) of ``law``.

    Raises
    ------
    ValueError
        A law with no paced kernel (the open loop).
    """
    if isinstance(law, IndependentPid):
        return paced_pid, False
    if isinstance(law, SupervisedController):
        return paced_supervised, True
    raise ValueError(f'law {type(law).__name__}: the paced loop runs IndependentPid or '
                     'SupervisedController')


def record_for(law, plant, rows: int, every: int,
               diagnostic_rows: Optional[int] = None) -> PacedRecord:
    """A :class:`PacedRecord` sized for ``law`` (its terms and estimates) and the plant
    state ``plant`` (its hysteresis state): ``rows`` steps, diagnostics every ``every``."""
    estimates = law.estimates()
    size = 0 if estimates is None else (len(estimates.parameters)
                                        + len(estimates.covariance_diagonal) + 3)
    return new_record(rows, len(plant.hysteresis), len(law.term_layout.split(',')), size,
                      every, diagnostic_rows)


def after_supervised_block(law: SupervisedController, done: int, record: PacedRecord) -> None:
    """After a supervised block that ended at step ``done``: ``law.report()`` (its switch
    and hand-over events), and if there was one, step done − 1's source recorded again as
    the controller node records it, after the hand-over (which may schedule the PID in the
    hold's place; without one the kernel's record stands). This runs in the loop thread's
    hand-over between blocks, where every µs of Python delays the next block's first step."""
    if law.report() and done > 0:
        record.command[(done - 1) % record.command.shape[0], 4] = law.source


def period_ns(sample_period_s: float, pace: Union[float, str]) -> int:
    """The wall-clock period [ns] of a step of Ts = ``sample_period_s`` at ``pace`` (a
    factor > 0, 1.0 real time, 0.1 ten times slower; or 'max': 0, no waiting).

    Raises
    ------
    ValueError
        ``pace`` is neither 'max' nor a finite number > 0.
    """
    if pace == 'max':
        return 0
    if isinstance(pace, bool) or not isinstance(pace, (int, float)) or not 0 < pace < np.inf:
        raise ValueError(f"pace = {pace!r}: must be 'max' or a number > 0 "
                         '(1.0 real time, 0.1 ten times slower)')
    return int(round(sample_period_s * 1e9 / pace))


def run_paced(stage: SimulatedStage, law, reference: np.ndarray, steps: int,
              pace: Union[float, str] = 1.0, block_steps: int = 1000,
              spin_ns: int = DEFAULT_SPIN_NS, timer_slack_ns: int = 1,
              lead_ns: int = 1_000_000, safety: Optional[SafetyState] = None,
              record: Optional[PacedRecord] = None) -> PacedRun:
    """Run ``law`` (an :class:`~pos_controller.pid.IndependentPid` or a
    :class:`~pos_controller.supervisor.SupervisedController`) on the simulated ``stage`` for
    ``steps`` steps of ``reference`` ((steps + 1, 2) [rad], r(k) at row k), paced.

    Blocks of ``block_steps`` steps, each a compiled call without the GIL; the calling
    thread's timer slack is set to ``timer_slack_ns``
    (:func:`~pos_realtime.clock.set_timer_slack_ns`; None leaves it); step 0's deadline is
    ``lead_ns`` after the call. ``safety`` is stepped after the law, as in
    :func:`pos_simulation.simulation.simulate` (by default with its checks off); after a trip
    the run ends at the step its safe ramp reached 0 V (the arrays are cut there).
    ``record`` (:func:`record_for`) receives what the nodes record (by default nothing is
    kept).

    Raises
    ------
    ValueError
        A bad ``pace``, ``steps`` < 0, ``block_steps`` < 1, a reference too short, or a law
        with no compiled step.
    """
    ts = stage.sample_period_s
    period = period_ns(ts, pace)
    if steps < 0 or block_steps < 1:
        raise ValueError(f'steps = {steps!r}, block_steps = {block_steps!r}: must be ≥ 0, ≥ 1')
    reference = np.ascontiguousarray(reference, dtype=float)
    if reference.shape[0] < steps + 1 or reference.shape[1:] != (2,):
        raise ValueError(f'reference of shape {reference.shape}: must be ({steps + 1}, 2)')
    kernel, supervised = kernel_of(law)
    if safety is None:
        safety = default_safety(law, ts, enabled=False)
    if timer_slack_ns is not None:
        set_timer_slack_ns(timer_slack_ns)
    truth, measured, u = np.empty((steps, 2)), np.empty((steps, 2)), np.empty((steps, 2))
    lateness = np.full(steps, _NOT_STAMPED, dtype=np.int64)
    io_latency = np.full(steps, _NOT_STAMPED, dtype=np.int64)
    missed = np.zeros(steps, dtype=np.bool_)
    if record is None:
        # What the nodes record is not wanted here: a ring of one row, diagnostics at step 0.
        record = record_for(law, stage.plant.state, 1, _NEVER)
    timing = new_timing(monotonic_ns() + lead_ns, period, spin_ns)
    done = 0
    status = safety.status[0]
    while done < steps and not status['done']:
        stop = min(done + block_steps, steps)
        plant = stage.kernel_state(stop - done)
        done = kernel(done, stop, timing, reference, law.state, truth, measured, u,
                      lateness, io_latency, missed, plant, safety, record)
        if supervised:
            after_supervised_block(law, done, record)
    wall_s = (monotonic_ns() - timing[TIMING_T0]) / 1e9
    return PacedRun(truth[:done], measured[:done], u[:done], lateness[:done], io_latency[:done],
                    missed[:done],
                    int(timing[TIMING_T0]), period, wall_s)
