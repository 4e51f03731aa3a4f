"""MVSTC under a guard, with the PID as a bumpless fallback (ROS-free).

Every step both laws see the measurement: the MVSTC estimator keeps learning from the input
actually applied, and the PID's integrator tracks that input (it takes u − (P + D)), so
whichever law drives the stage, the other can take over without a jump. Handing back from
PID to MVSTC is bumpless too with the ``relative_steady_state`` weighting, whose input is
continuous in the model (the paper's weighting may step): at the hand-back the difference
between the last applied input and MVSTC's first one is added to MVSTC's input and decays
with time constant ``handback_s``, so the input itself never jumps.

The guard falls back to the PID when the prediction error stays above
``max_prediction_error_urad`` for ``error_steps`` steps (divergence), the dynamic parameters
jump by more than ``max_parameter_jump`` in one step (bursting), the input saturates for
``saturated_steps`` steps, or a value is not finite. Health: OK, DEGRADED (a symptom seen),
FALLBACK; each transition an event. The step it trips holds the last healthy input; then a
PID checked stable takes over, or the hold continues (:mod:`pos_controller.fallback`; the
reasons and the measured margins: docs/mvstc.md, "Guard and fallback").

One step is one numba kernel, :func:`law_step` (MVSTC's step, the guard, the PID and the
choice of input, with the GIL released; a compiled loop calls it as it is); its state is a
:class:`SupervisedState` of arrays and records read by field name. What the kernel reports
— a trip (``counts['trip_reason']``), a model switch (``counts['switched']``) — the
Python side turns into events and the hand-over (:meth:`SupervisedController.report`),
which it writes back by name: the PID's gains into the double-buffered ``params``, the
hold into ``counts``.
"""

import math
from dataclasses import dataclass, replace
from typing import Any, List, Mapping, NamedTuple, Optional, Sequence, Tuple

import numpy as np
from numba import njit

from pos_common.errors import ConfigError
from pos_common.message_constants import (HEALTH_DEGRADED, HEALTH_FALLBACK, HEALTH_OK,
                                          SOURCE_MVSTC, SOURCE_OPEN_LOOP, SOURCE_PID)
from pos_common.param_spec import parameter_fields
from pos_controller.errors import ControllerConfigError
from pos_controller.fallback import (MAX_HALVINGS, MIN_RECORD_STEPS, RECORD_BETTER,
                                     ScheduledGains, closed_loop_radius, likely_measurement_delay,
                                     model_residual, record_model, record_radius, schedule_pid)
from pos_controller.law import (CompiledStep, Estimates, SampleDefence, live_parameters,
                                new_control, pending_slot, request)
from pos_controller.mvstc import (MVSTC_COUNTS, MVSTC_PARAMETERS, MVSTC_SETTINGS, MvstcConfig,
                                  MvstcState, mvstc_begin, mvstc_finish, mvstc_state,
                                  parameter_layout, write_parameters, write_settings)
from pos_controller.parameters import PARAMETERS
from pos_controller.pid import (PID_AXIS, PID_GAINS, PID_TERM_LAYOUT, PidGains,
                                check_pid_settings, pid_update, write_gains)
from pos_controller.safety import safety_step
from pos_controller.switching import switch_text
from pos_stage_model.units import URAD

__all__ = ['GuardConfig', 'SupervisedController', 'SupervisedState', 'law_step',
           'safe_law_step', 'hand_over',
           'ordered_history', 'retune_request', 'HISTORY_STEPS', 'MVSTC_TERM_LAYOUT']

HISTORY_STEPS = 2000
"""Steps of measurement and input the delay diagnosis reads at a hand-over (0.2 s)."""
MVSTC_TERM_LAYOUT = 'prediction_x_urad,prediction_y_urad,mv_x_v,mv_y_v'
_PER_URAD = 1.0 / URAD
_NO_REASON, _NON_FINITE, _PREDICTION, _JUMP, _SATURATION = range(5)
"""The guard's reasons to trip (``counts['trip_reason']``)."""


def retune_request(values: Mapping[str, Any], changed: Sequence[str], mvstc_config
                   ) -> Tuple[List[PidGains], dict]:
    """(PID gains per axis, MVSTC's changed settings by field name) of a live retune,
    refusing a switch to open loop and checking every setting against ``mvstc_config``'s
    rules, so nothing changes unless all of it can."""
    if 'control_law' in changed and values['control_law'] == 'open_loop':
        raise ConfigError("parameter 'control_law' = 'open_loop': switch only between "
                          "'pid' and 'mvstc' while running")
    gains = [PidGains.from_values(values, axis) for axis in 'xy']
    mvstc_changes = {name.split('.', 1)[1]: values[name] for name in changed
                     if name.startswith('mvstc.')}
    if mvstc_changes:
        replace(mvstc_config, **mvstc_changes)    # raises on a bad combination
    return gains, mvstc_changes


def ordered_history(ring: np.ndarray, count: int) -> np.ndarray:
    """The rows of a ring buffer written ``count`` times, oldest first."""
    if count < len(ring):
        return ring[:count].copy()
    at = count % len(ring)
    return np.concatenate([ring[at:], ring[:at]])


def hand_over(law, reason: str, theta: np.ndarray, delay: int, gains, sample_period_s: float,
              history: np.ndarray, safe_u: np.ndarray) -> List[Tuple[str, str]]:
    """The guard tripped for ``reason``: schedule the PID (:mod:`pos_controller.fallback`)
    on MVSTC's last healthy model ``theta`` or, when the record ``history`` fits another
    model clearly better, on that record's fits; or hold ``safe_u``. Tell
    ``law.schedule``; return the events: the hand-over, and the likely cause when the
    record fits another measurement delay better."""
    events = []
    models = []                    # (name, spectral radius of a gain set)
    record_better = False
    if len(history) >= MIN_RECORD_STEPS:
        measured, applied = history[:, :2], history[:, 2:]
        best, residuals = likely_measurement_delay(measured, applied)
        known = model_residual(theta, delay, measured, applied)
        record_better = not (residuals[best] >= RECORD_BETTER * known)
        if record_better:
            for steps in (len(history), MIN_RECORD_STEPS):
                fit, _ = record_model(measured[-steps:], applied[-steps:], best)
                if np.all(np.isfinite(fit)):
                    models.append((f'the last {steps} steps\' fit (delay {best})',
                                   lambda g, fit=fit: record_radius(fit, best, g,
                                                                    sample_period_s)))
        configured = min(delay, len(residuals) - 1)
        if best != delay and residuals[best] < 0.5 * residuals[configured]:
            events.append(('measurement_delay_suspected', (
                f'the last {len(history)} steps fit a sensor delay of {best} samples (rms '
                f'residual {residuals[best]:.2f} urad against {residuals[configured]:.2f} '
                f'with {delay}): set mvstc.measurement_delay_steps to {best} if the sensor '
                f'lags')))
    if not record_better and np.all(np.isfinite(theta)):
        models.append(('MVSTC\'s last healthy model', lambda g: closed_loop_radius(
            theta, delay, g, sample_period_s)))
    scheduled = (schedule_pid(lambda g: max(radius(g) for _, radius in models), gains)
                 if models else None)
    law.schedule(scheduled)
    names = ' and '.join(name for name, _ in models) or 'no finite model'
    if scheduled is not None:
        text = (f'MVSTC -> PID: {reason}; PID gains x {scheduled.scale:g}, the largest 2^-k '
                f'stable with 12 dB of gain margin on {names} (pole radius '
                f'{scheduled.pole_radius:.5f})')
    else:
        text = (f'MVSTC -> hold: {reason}; no PID gains x 2^-k (k <= {MAX_HALVINGS}) are '
                f'stable with 12 dB of gain margin on {names}: holding u = ({safe_u[0]:.3f}, '
                f'{safe_u[1]:.3f}) V, the last input while healthy')
    return [('estimator_fallback', text)] + events


@dataclass(frozen=True)
@parameter_fields(PARAMETERS, prefix='guard.', error=ControllerConfigError)
class GuardConfig:
    """Estimator guard thresholds (see module docstring): parameters ``guard.*``, whose
    defaults and ranges these fields take."""

    enabled: bool
    max_prediction_error_urad: float
    error_steps: int
    max_parameter_jump: float
    saturated_steps: int
    handback_s: float


SUPERVISED_SETTINGS = np.dtype(MVSTC_SETTINGS + [
    ('guard', np.bool_), ('error_steps', np.int64), ('saturated_steps', np.int64),
    ('max_prediction_error', np.float64), ('max_jump', np.float64),
    ('handback_decay', np.float64), ('ts', np.float64)], align=True)
"""MVSTC's settings, the guard's (GuardConfig; ``handback_decay`` = exp(−Ts / handback_s))
and Ts [s]."""
SUPERVISED_PARAMETERS = np.dtype(PID_GAINS + MVSTC_PARAMETERS, align=True)
"""The live settings (double-buffered, shape (2,)): the PID's gains and MVSTC's."""
SUPERVISED_COUNTS = np.dtype(MVSTC_COUNTS + [
    ('selected_mvstc', np.bool_), ('fallen_back', np.bool_), ('hold', np.bool_),
    ('was_mvstc', np.bool_), ('health', np.int64), ('error_run', np.int64),
    ('saturated_run', np.int64), ('history_count', np.int64), ('trip_reason', np.int64),
    ('trip_value', np.float64)], align=True)
"""MVSTC's counters; the operator's choice, the fallback and its hold, whether MVSTC drove
the last step, HEALTH_*, the guard's runs, the record's rows written, and the guard's trip
of this step (reason, value)."""


SupervisedState = NamedTuple('SupervisedState', [(name, np.ndarray) for name in (
    *MvstcState._fields, 'pid_axes', 'handback', 'last_u', 'safe_u', 'safe_theta', 'history',
    'small', 'saturated_pid', 'settings', 'params', 'control', 'counts')])
SupervisedState.__doc__ = """MVSTC's arrays (:class:`~pos_controller.mvstc.MvstcState`'s
fields), the PID's axes (PID_AXIS), the hand-back offset [V], the last input, the last one
while healthy [V] and the model then, the record (HISTORY_STEPS, 4) of (measurement [µrad],
input [V]) — a ring —, scratch, and the records ``settings`` (1,), ``params`` (2,: the
double buffer), ``control`` (1,) and ``counts`` (1,)."""


# The entries a node calls every step take no reference counts (``_nrt=False``: they
# allocate nothing): a call then unboxes its 30-odd arrays without a MemInfo each, 3 µs
# less per step (and inlined, as in the compiled loops, they take their caller's options).
@njit(cache=True, nogil=True, error_model='numpy', inline='always', _nrt=False)
def law_step(reference_rad, measured_rad, state, u, saturated, terms):
    """One step of MVSTC under its guard, with the PID as bumpless fallback: r(k+1), y(k)
    (2,) [rad] → u (2,) [V], saturated (2,), terms (10,) (MVSTC_TERM_LAYOUT then the PID's).
    A pending change of the live settings lands first. When the guard trips (``counts``'
    ``trip_reason``, ``trip_value``) the step holds ``safe_u``, and the caller decides the
    next steps (:meth:`SupervisedController.report`); ``counts['switched']`` says MVSTC
    switched models."""
    p = live_parameters(state.params, state.control)
    settings, counts, small = state.settings[0], state.counts[0], state.small
    demand, minimum_variance, rest = small[0:2], small[2:4], small[4:6]
    prediction, u_pid = small[6:8], small[8:10]
    mvstc_begin(reference_rad, measured_rad, state, settings, p, counts, demand,
                minimum_variance, rest)
    limit = settings.u_limit
    error = max(abs(state.prediction_error[0]), abs(state.prediction_error[1]))
    counts.error_run = counts.error_run + 1 if error > settings.max_prediction_error else 0
    outside = abs(demand[0]) > limit or abs(demand[1]) > limit
    counts.saturated_run = counts.saturated_run + 1 if outside else 0
    finite = math.isfinite(demand[0]) and math.isfinite(demand[1])
    theta = state.theta
    for i in range(theta.shape[0]):
        for m in range(2):
            if not math.isfinite(theta[i, m]):
                finite = False
    reason, value = _NO_REASON, 0.0
    if not finite:
        reason = _NON_FINITE
    elif counts.error_run >= settings.error_steps:
        reason, value = _PREDICTION, error
    elif counts.last_change > settings.max_jump:
        reason, value = _JUMP, counts.last_change
    elif counts.saturated_run >= settings.saturated_steps:
        reason = _SATURATION
    active_mvstc = counts.selected_mvstc and not counts.fallen_back
    counts.trip_reason, counts.trip_value = _NO_REASON, 0.0
    if reason != _NO_REASON and settings.guard and active_mvstc:
        # This step holds the last healthy input; the next one is the scheduled PID's or
        # still the hold (hand_over).
        counts.fallen_back = True
        counts.hold = True
        counts.trip_reason, counts.trip_value = reason, value
    counts.health = (HEALTH_FALLBACK if counts.fallen_back else HEALTH_DEGRADED
                     if counts.error_run or counts.saturated_run else HEALTH_OK)
    axes = state.pid_axes
    pid_update(axes, p, settings.ts, limit, reference_rad, measured_rad, u_pid,
               state.saturated_pid, terms, 4)
    active_mvstc = counts.selected_mvstc and not counts.fallen_back
    handback = state.handback
    if counts.fallen_back and counts.hold:
        for axis in range(2):
            u[axis], saturated[axis] = state.safe_u[axis], False
            axes[axis].integral = u[axis] - axes[axis].others      # bumpless later
    elif active_mvstc and math.isfinite(demand[0]) and math.isfinite(demand[1]):
        if not counts.was_mvstc:
            handback[0] = state.last_u[0] - demand[0]
            handback[1] = state.last_u[1] - demand[1]
        for i in range(2):
            demand[i] = demand[i] + handback[i]
            handback[i] *= settings.handback_decay
            u[i] = min(max(demand[i], -limit), limit)
            saturated[i] = abs(demand[i]) > limit
        for axis in range(2):
            axes[axis].integral = u[axis] - axes[axis].others
    else:
        for i in range(2):
            u[i], saturated[i] = u_pid[i], state.saturated_pid[i]
    mvstc_finish(u, state, counts, rest, prediction)
    counts.was_mvstc = active_mvstc
    state.last_u[0], state.last_u[1] = u[0], u[1]
    if counts.health == HEALTH_OK:
        state.safe_u[0], state.safe_u[1] = u[0], u[1]
        for i in range(theta.shape[0]):
            state.safe_theta[i, 0], state.safe_theta[i, 1] = theta[i, 0], theta[i, 1]
    history = state.history
    row = counts.history_count % history.shape[0]
    history[row, 0] = measured_rad[0] * _PER_URAD
    history[row, 1] = measured_rad[1] * _PER_URAD
    history[row, 2], history[row, 3] = u[0], u[1]
    counts.history_count += 1
    terms[0], terms[1] = prediction[0], prediction[1]
    terms[2], terms[3] = minimum_variance[0], minimum_variance[1]


@njit(cache=True, nogil=True, error_model='numpy', _nrt=False)
def safe_law_step(reference_rad, measured_rad, state, u, saturated, terms, safety, applied):
    """:func:`law_step` and the safety step in one call (what a node steps): u is the
    law's drive, ``applied`` (2,) [V] the stage's; True at the step the safety step
    trips."""
    law_step(reference_rad, measured_rad, state, u, saturated, terms)
    return safety_step(measured_rad, u, safety, applied)


@njit(cache=True, nogil=True, _nrt=False)
def fill_estimates(theta, covariance, prediction_error, out):
    """The estimates in ``write_estimates``' layout (pos_controller.law): Θ column after
    column (``theta.T.ravel()``), the covariance's diagonal, its trace added from the first
    to the last, and the prediction error [µrad] in rad."""
    rows, columns = theta.shape
    k = 0
    for j in range(columns):
        for i in range(rows):
            out[k] = theta[i, j]
            k += 1
    n = covariance.shape[0]
    trace = covariance[0, 0]
    for i in range(n):
        out[k + i] = covariance[i, i]
        if i > 0:
            trace = trace + covariance[i, i]
    out[k + n] = trace
    out[k + n + 1] = prediction_error[0] * URAD
    out[k + n + 2] = prediction_error[1] * URAD


_REASONS = {
    _NON_FINITE: lambda guard, value: 'non-finite estimate or input',
    _PREDICTION: lambda guard, value: (f'prediction error {value:.1f} urad above '
                                       f'{guard.max_prediction_error_urad:g} urad for '
                                       f'{guard.error_steps} steps'),
    _JUMP: lambda guard, value: f'parameters jumped by {100 * value:.0f} % in one step',
    _SATURATION: lambda guard, value: f'input saturated for {guard.saturated_steps} steps',
}


def supervised_state(config: MvstcConfig, gains: Sequence[PidGains], guard: GuardConfig,
                     sample_period_s: float, law: str) -> SupervisedState:
    """The supervised law's state before its first step."""
    mvstc: MvstcState = mvstc_state(config, sample_period_s)
    settings = np.zeros(1, SUPERVISED_SETTINGS)
    write_settings(settings[0], config)
    record = settings[0]
    record['guard'], record['error_steps'] = guard.enabled, guard.error_steps
    record['saturated_steps'] = guard.saturated_steps
    record['max_prediction_error'] = guard.max_prediction_error_urad
    record['max_jump'] = guard.max_parameter_jump
    record['handback_decay'] = (float(np.exp(-sample_period_s / guard.handback_s))
                                if guard.handback_s > 0 else 0.0)
    record['ts'] = sample_period_s
    params = np.zeros(2, SUPERVISED_PARAMETERS)
    write_gains(params[0], gains, sample_period_s)
    write_parameters(params[0], config, mvstc.b0_initial)
    counts = np.zeros(1, SUPERVISED_COUNTS)
    counts[0]['selected_mvstc'] = counts[0]['was_mvstc'] = law == 'mvstc'
    return SupervisedState(
        **mvstc._asdict(), pid_axes=np.zeros(2, PID_AXIS), handback=np.zeros(2),
        last_u=np.zeros(2), safe_u=np.zeros(2), safe_theta=mvstc.theta.copy(),
        history=np.zeros((HISTORY_STEPS, 4)), small=np.zeros(10),
        saturated_pid=np.zeros(2, dtype=np.bool_), settings=settings, params=params,
        control=new_control(), counts=counts)


class SupervisedController(CompiledStep):
    """MVSTC or PID, with the guard: a :class:`~pos_controller.law.ControlLaw`; ``law`` is
    the operator's first choice ('mvstc' or 'pid')."""

    law_step = staticmethod(law_step)
    safe_law_step = staticmethod(safe_law_step)

    def __init__(self, config: MvstcConfig, gains: Sequence[PidGains], guard: GuardConfig,
                 sample_period_s: float, law: str = 'mvstc'):
        check_pid_settings(sample_period_s, config.u_limit_v)
        self.config, self.guard, self.sample_period_s = config, guard, sample_period_s
        self.delay = config.measurement_delay_steps
        self.state = supervised_state(config, gains, guard, sample_period_s, law)
        self.counts = self.state.counts[0]        # a view: the kernel's counters by name
        # What report() reads after every step, as views of their fields (faster to read
        # than a field of the record).
        self._switched, self._trip_reason = (self.state.counts['switched'],
                                             self.state.counts['trip_reason'])
        # The PID's gains as configured (scheduled down at a hand-over, restored when the
        # operator chooses MVSTC again).
        self.configured_gains = tuple(gains)
        self.term_layout = MVSTC_TERM_LAYOUT + ',' + PID_TERM_LAYOUT
        self.parameter_layout = parameter_layout(self.delay)
        self._u, self._saturated = np.empty(2), np.zeros(2, dtype=np.bool_)
        self._terms = np.empty(10)
        self.events: List[Tuple[str, str]] = []
        self.defence = SampleDefence(len(self.term_layout.split(',')))

    @property
    def selected(self) -> str:
        """The operator's choice: 'mvstc' or 'pid'."""
        return 'mvstc' if self.counts['selected_mvstc'] else 'pid'

    @property
    def active(self) -> str:
        """'mvstc', 'pid', or 'hold' (fallen back with no PID stable on MVSTC's model)."""
        if self.counts['fallen_back'] and self.counts['hold']:
            return 'hold'
        return 'pid' if self.counts['fallen_back'] or self.selected == 'pid' else 'mvstc'

    @property
    def source(self) -> int:
        return {'pid': SOURCE_PID, 'mvstc': SOURCE_MVSTC, 'hold': SOURCE_OPEN_LOOP}[self.active]

    @property
    def health(self) -> int:
        return int(self.counts['health'])

    @property
    def theta(self) -> np.ndarray:
        """MVSTC's estimate Θ (n, 2), the kernel's own array."""
        return self.state.theta

    @property
    def b0(self) -> np.ndarray:
        """MVSTC's current B0 (2×2, µrad/V); in the implicit form, the fixed initial B0."""
        if self.config.form == 'implicit':
            return self.state.b0_initial.copy()
        return self.state.theta[4:6].T.copy()

    def _write_gains(self, gains) -> None:
        write_gains(pending_slot(self.state.params, self.state.control), gains,
                    self.sample_period_s)
        request(self.state.control)

    def select(self, law: str) -> None:
        """Operator's choice ('mvstc' or 'pid'); choosing MVSTC again clears a fallback."""
        counts = self.counts
        if law != self.selected or (law == 'mvstc' and counts['fallen_back']):
            self.events.append(('law_switch', f'control law {self.active} -> {law} '
                                              '(operator)'))
        counts['selected_mvstc'] = law == 'mvstc'
        if law == 'mvstc':
            counts['fallen_back'] = counts['hold'] = False
            counts['error_run'] = counts['saturated_run'] = 0
            self._write_gains(self.configured_gains)

    def schedule(self, scheduled: Optional[ScheduledGains]) -> None:
        """Take the hand-over's decision: the scheduled PID, or (None) the hold."""
        self.counts['hold'] = scheduled is None
        if scheduled is not None:
            self._write_gains(scheduled.gains)

    def _after_step(self) -> None:
        self.report()

    def report(self) -> bool:
        """After a step of :func:`law_step`: its model switch as an event, and if the guard
        tripped, the hand-over (its rules and events: :func:`hand_over`); whether there was
        either (else nothing changed)."""
        switched, tripped = self._switched[0], self._trip_reason[0] != _NO_REASON
        if not (switched or tripped):
            return False
        counts = self.counts
        if switched:
            self.events.append(('model_switch', switch_text(
                int(counts['candidate']), float(counts['switch_error_active']),
                float(counts['switch_error_standby']))))
        if tripped:
            reason = _REASONS[int(counts['trip_reason'])](self.guard, float(counts['trip_value']))
            self.events.extend(hand_over(
                self, reason, self.state.safe_theta.copy(), self.delay, self.configured_gains,
                self.sample_period_s, self.recent_history(), self.state.safe_u.copy()))
        return True

    def recent_history(self) -> np.ndarray:
        """The last steps' (measurement x, y [µrad], applied input x, y [V]), oldest first."""
        return ordered_history(self.state.history, int(self.counts['history_count']))

    def take_events(self) -> List[Tuple[str, str]]:
        events, self.events = self.events, []
        return events

    def estimates_into(self, out: np.ndarray) -> None:
        fill_estimates(self.state.theta, self.state.covariance, self.state.prediction_error,
                       out)

    def estimates(self) -> Estimates:
        parameters, variances = self.state.theta.size, self.state.covariance.shape[0]
        values = np.empty(parameters + variances + 3)
        self.estimates_into(values)
        end = parameters + variances
        return Estimates(values[:parameters], self.parameter_layout, values[parameters:end],
                         float(values[end]), values[end + 1:], int(self.counts['outliers']))

    def retune(self, values: Mapping[str, Any], changed: Sequence[str]) -> None:
        """``control_law`` (pid ↔ mvstc, bumpless), the PID gains and MVSTC's retunable
        settings while running, from the next step on; everything is checked before
        anything changes."""
        gains, mvstc_changes = retune_request(values, changed, self.config)
        if 'control_law' in changed:
            self.select(values['control_law'])
        self.configured_gains = tuple(gains)
        slot = pending_slot(self.state.params, self.state.control)
        write_gains(slot, gains, self.sample_period_s)
        if mvstc_changes:
            self.config = replace(self.config, **mvstc_changes)
            write_parameters(slot, self.config, self.state.b0_initial)
        request(self.state.control)
