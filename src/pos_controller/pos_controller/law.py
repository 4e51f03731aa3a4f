"""The interface every control law implements (ROS-free), and what a step returns.

A law is stepped once per lockstep step k: ``update(r(k+1), y(k))`` with the reference it
aims at [rad] and the measurement of step k [rad] returns the control signal u(k) [V] the
plant applies over [k·Ts, (k+1)·Ts). The node holds no control logic: it reads everything it
publishes from this interface (:mod:`pos_controller.controller_node`).
"""

import math
from typing import Any, List, Mapping, NamedTuple, Optional, Protocol, Sequence, Tuple

import numpy as np
from numba import njit

from pos_common.compiled import BoundEntry, is_vector

__all__ = ['ControlLaw', 'LawOutput', 'Estimates', 'SampleDefence', 'NON_FINITE_SAMPLE',
           'WARNING_EVENTS', 'write_estimates', 'WithoutEstimator', 'CompiledStep', 'CONTROL',
           'new_control', 'live_parameters', 'pending_slot', 'request', 'outliers_text']

CONTROL = np.dtype([('active', np.int64), ('pending', np.bool_), ('landed_step', np.int64),
                    ('step', np.int64)], align=True)
"""The control record of a law's double-buffered live parameters (shape (1,)): the slot
the kernel reads (``active``, 0 or 1), whether the other slot holds a change waiting
(``pending``), the step at which the last change took effect (``landed_step``, -1: none)
and the steps the kernel has begun (``step``)."""


def new_control() -> np.ndarray:
    """A control record: slot 0 active, nothing pending, no change landed yet."""
    control = np.zeros(1, CONTROL)
    control[0]['landed_step'] = -1
    return control


def pending_slot(parameters: np.ndarray, control: np.ndarray) -> np.void:
    """The slot (a view) a live change writes into: the inactive one, first made a copy
    of the active unless a change is already pending there. Raise ``control['pending']``
    after writing (:func:`request`), and the kernel takes it at the start of its next step."""
    record = control[0]
    inactive = 1 - int(record['active'])
    if not record['pending']:
        parameters[inactive] = parameters[int(record['active'])]
    return parameters[inactive]


def request(control: np.ndarray) -> None:
    """The change written into :func:`pending_slot` is complete: take it at the next step."""
    control[0]['pending'] = True


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def live_parameters(parameters, control):
    """At the start of a step: the parameters to use (a record), after taking a pending
    change (the active slot swapped, the step it lands at recorded). The step is written
    into the same record every step, so no compiled loop can hoist the flag's load."""
    record = control[0]
    step = record.step
    if record.pending:
        record.active = 1 - record.active
        record.pending = False
        record.landed_step = step
    record.step = step + 1
    return parameters[record.active]


class LawOutput(NamedTuple):
    """One step of a law.

    u_v : (2,) control signal after the law's own saturation [V]
    saturated : (2,) whether the unsaturated demand was beyond the limit, per axis
    terms : (n,) internal terms named by the law's ``term_layout`` (units in the names)
    """

    u_v: np.ndarray
    saturated: Sequence[bool]
    terms: np.ndarray


class Estimates(NamedTuple):
    """An adaptive law's model as of this step.

    parameters : (P,) estimates, named by ``parameter_layout`` (µrad and V)
    parameter_layout : comma-separated names
    covariance_diagonal : (P,) their variances
    covariance_trace : trace of the covariance
    prediction_error_rad : (2,) one-step prediction error of the newest measurement [rad]
    outliers_ignored : isolated outliers the estimator has not learned so far
    """

    parameters: np.ndarray
    parameter_layout: str
    covariance_diagonal: np.ndarray
    covariance_trace: float
    prediction_error_rad: np.ndarray
    outliers_ignored: int = 0


class ControlLaw(Protocol):
    """A control law (PID, MVSTC under its guard, open loop).

    Attributes
    ----------
    source : int
        ``DriveCommand.SOURCE_*`` of the law driving the stage now.
    term_layout : str
        Names of ``LawOutput.terms``.
    health : int
        ``ControllerDiagnostics.HEALTH_*`` (OK for laws without an estimator).
    """

    source: int
    term_layout: str
    health: int

    def update(self, reference_rad, measured_rad) -> LawOutput:
        """Step k: r(k+1) (2,) [rad] and y(k) (2,) [rad] → u(k)."""

    def take_events(self) -> List[Tuple[str, str]]:
        """(code, text) of what happened since the last call (fallbacks, switches)."""

    def estimates(self) -> Optional[Estimates]:
        """The adaptive model, or None for a law without one."""

    def estimates_into(self, out: np.ndarray) -> None:
        """The numbers of :meth:`estimates` written into ``out`` (:func:`write_estimates`'s
        layout), allocating nothing: what a node records every step. Only for a law whose
        ``estimates()`` is not None."""

    def retune(self, values: Mapping[str, Any], changed: Sequence[str]) -> None:
        """Take the parameters ``changed`` from ``values`` (all of the node's values after
        the change) while running. Checks everything first and raises
        :class:`~pos_common.errors.ConfigError` without changing anything if one of them
        cannot be taken."""


class CompiledStep:
    """A law stepped by one compiled call (the PID, the supervised controller): the class
    names its kernels ``law_step`` (reference r(k+1), measured y(k) [rad], state, u [V],
    saturated, terms) and ``safe_law_step`` (the same, then the safety step: safety state,
    the stage's drive ``applied`` (2,) [V]; True at the step it trips); the instance has
    ``state``, ``defence`` (:class:`SampleDefence`), ``events`` and the output buffers
    ``_u``, ``_saturated``, ``_terms``. A non-finite sample is ignored, the last input held
    (:class:`SampleDefence`); :meth:`_after_step` runs after each compiled step."""

    def _after_step(self) -> None:
        """What the law does in Python after a compiled step (nothing by default)."""

    def update(self, reference_rad, measured_rad) -> 'LawOutput':
        """One step: (u (2,) [V], saturated (2,), terms in ``term_layout``)."""
        held = self.defence.held(reference_rad, measured_rad, self.events)
        if held is not None:
            return held
        reference = np.ascontiguousarray(reference_rad, dtype=float)
        measured = np.ascontiguousarray(measured_rad, dtype=float)
        step = (self._entry('law_step') if reference.ndim == measured.ndim == 1
                else _Dispatched(self.law_step))
        step(self.state, None, reference, measured, self.state, self._u, self._saturated,
             self._terms)
        self._after_step()
        return self._output()

    def safe_update(self, reference_rad, measured_rad, safety, applied):
        """:meth:`update` and the safety step (``safety`` a
        :class:`~pos_controller.safety.SafetyState`) in one compiled call: (the output,
        tripped at this step); the stage's drive into ``applied`` (2,) [V]."""
        held = self.defence.held(reference_rad, measured_rad, self.events)
        measured = np.ascontiguousarray(measured_rad, dtype=float)
        if held is not None:
            # Imported here, not per step (an import costs microseconds): safety imports
            # the laws.
            from pos_controller.safety import safety_step
            return held, safety_step(measured, held.u_v, safety, applied)
        reference = np.ascontiguousarray(reference_rad, dtype=float)
        step = (self._entry('safe_law_step') if reference.ndim == measured.ndim == 1
                and is_vector(applied) else _Dispatched(self.safe_law_step))
        tripped = step(self.state, safety, reference, measured, self.state, self._u,
                       self._saturated, self._terms, safety, applied)
        self._after_step()
        return self._output(), tripped

    def _entry(self, kernel: str) -> BoundEntry:
        """The kernel ``kernel`` without numba's type dispatch: the state, the buffers and
        the safety state are the same objects step after step, the vectors checked
        (:class:`~pos_common.compiled.BoundEntry`)."""
        entries = self.__dict__.setdefault('_entries', {})
        if kernel not in entries:
            entries[kernel] = BoundEntry(getattr(type(self), kernel))
        return entries[kernel]

    def _output(self) -> 'LawOutput':
        return self.defence.remember(LawOutput(self._u.copy(), self._saturated.tolist(),
                                               self._terms.copy()))


class _Dispatched:
    """A kernel called as BoundEntry calls it, through numba's dispatcher (what is not a
    vector of the usual types: numba types it, or refuses it)."""

    def __init__(self, kernel):
        self.kernel = kernel

    def __call__(self, state, other, *arguments):
        return self.kernel(*arguments)


class WithoutEstimator:
    """What a law without an estimator answers (PID, open loop): its events, no estimates."""

    events: List[Tuple[str, str]]

    def take_events(self) -> List[Tuple[str, str]]:
        events, self.events = self.events, []
        return events

    def estimates(self):
        return None

    def estimates_into(self, out) -> None:
        raise TypeError(f'{type(self).__name__} has no estimator (its estimates() is None)')


def write_estimates(estimates: Estimates, out: np.ndarray) -> None:
    """``estimates`` into ``out`` (P + V + 3,): the parameters, the covariance
    diagonal, the covariance trace and the prediction error [rad] (x, y), in that order —
    the recording's columns."""
    parameters, variances = len(estimates.parameters), len(estimates.covariance_diagonal)
    end = parameters + variances
    out[:parameters] = estimates.parameters
    out[parameters:end] = estimates.covariance_diagonal
    out[end] = estimates.covariance_trace
    out[end + 1:end + 3] = estimates.prediction_error_rad


def outliers_text(outliers: int) -> str:
    """The ``estimator_outliers`` event's text: ``outliers`` samples not learned so far."""
    return (f'the estimator has not learned {outliers} isolated sample(s) so far: '
            'prediction error above the outlier threshold, no other in the '
            "'mvstc.outlier_window' samples before")


NON_FINITE_SAMPLE = 'non_finite_sample'
"""Event code of a sample a law ignored."""
WARNING_EVENTS = ('estimator_fallback', 'measurement_delay_suspected')
"""A law's event codes a node publishes with SEVERITY_WARNING (the rest are INFO)."""


class SampleDefence:
    """A law's own defence against a non-finite sample (a NaN or ±inf measurement or
    reference), whoever calls it: the law ignores the sample — its state does not change,
    no estimator sees it — and holds its last input (0 V before any). Reported as a
    ``non_finite_sample`` event the first time and at the 10th, 100th, … (a node also counts
    each in its own rejections).

    Each law calls :meth:`held` first in ``update`` and, if that returns None, steps as usual
    and passes its output through :meth:`remember`.
    """

    def __init__(self, term_count: int):
        self.term_count = term_count
        self.last_u: Optional[np.ndarray] = None
        self.ignored = 0

    def held(self, reference_rad, measured_rad, events: list) -> Optional[LawOutput]:
        """None for a finite sample; else the held output (terms NaN), the event appended
        to ``events``."""
        r0, r1 = float(reference_rad[0]), float(reference_rad[1])
        y0, y1 = float(measured_rad[0]), float(measured_rad[1])
        if math.isfinite(r0) and math.isfinite(r1) and math.isfinite(y0) \
                and math.isfinite(y1):
            return None
        self.ignored += 1
        u = np.zeros(2) if self.last_u is None else self.last_u.copy()
        count = self.ignored
        while count % 10 == 0:
            count //= 10
        if count == 1:
            events.append((NON_FINITE_SAMPLE, (
                f'reference ({r0!r}, {r1!r}) rad, measurement ({y0!r}, {y1!r}) rad: sample '
                f'ignored, the last input ({u[0]:.3f}, {u[1]:.3f}) V held'
                + ('' if self.ignored == 1 else f' ({self.ignored} ignored so far)'))))
        return LawOutput(u, [False, False], np.full(self.term_count, np.nan))

    def remember(self, output: LawOutput) -> LawOutput:
        self.last_u = np.array(output.u_v, dtype=float)
        return output
