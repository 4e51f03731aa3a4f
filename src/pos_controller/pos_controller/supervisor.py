"""MVSTC under a guard, with the PID as a bumpless fallback (ROS-free).

Every step both laws see the measurement: the MVSTC estimator keeps learning from the input
actually applied, and the PID's integrator tracks that input (``AxisPid.track``), so
whichever law drives the stage, the other can take over without a jump. Handing back from
PID to MVSTC is bumpless too with the ``relative_steady_state`` weighting, whose input is
continuous in the model (the paper's weighting may step): at the hand-back the difference
between the last applied input and MVSTC's first one is added to MVSTC's input and decays
with time constant ``handback_s``, so the input itself never jumps.

The guard watches the estimator and falls back to PID when it diverges or bursts:

- the prediction error exceeds ``max_prediction_error_urad`` for ``error_steps`` steps in a
  row (divergence, or a plant the model no longer describes);
- the dynamic parameters (G, B) jump by more than ``max_parameter_jump`` (relative norm) in
  one step (bursting);
- the input saturates for ``saturated_steps`` steps in a row;
- a non-finite value appears anywhere.

Health: OK; DEGRADED (a symptom seen, not yet conclusive); FALLBACK (the PID drives after
the guard tripped); and the law chosen by the operator (``select``) is reported as OK.
Each transition is an event (code, text) the node publishes on ``/pos/events``.

The hand-over is safe (:mod:`pos_controller.fallback`): the step the guard trips holds the
last input applied while healthy; then the PID takes over with gains checked stable, with
12 dB of gain margin, on MVSTC's last healthy model or on the recent record's fit (whichever
describes the plant), or, if none is, the hold continues. So the thresholds can be tight:
a mount of the antenna, handled by model switching, saturates the input for up to 240 steps
and its prediction error stays under 70 µrad; a one-step predictor on a delayed sensor
saturates for good and is caught at 0.1 s, with the delay named.
"""

from dataclasses import dataclass, replace
from typing import Any, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from pos_common.errors import ConfigError
from pos_common.message_constants import (HEALTH_DEGRADED, HEALTH_FALLBACK, HEALTH_OK,
                                          SOURCE_MVSTC, SOURCE_OPEN_LOOP, SOURCE_PID)
from pos_common.param_spec import parameter_fields
from pos_controller.errors import ControllerConfigError
from pos_controller.fallback import (MAX_HALVINGS, MIN_RECORD_STEPS, RECORD_BETTER,
                                     ScheduledGains,
                                     closed_loop_radius, likely_measurement_delay,
                                     model_residual, record_model, record_radius,
                                     schedule_pid)
from pos_controller.law import Estimates, LawOutput, SampleDefence
from pos_controller.mvstc import Mvstc
from pos_controller.parameters import PARAMETERS
from pos_controller.pid import IndependentPid, PidGains

__all__ = ['GuardConfig', 'SupervisedController', 'hand_over', 'ordered_history',
           'retune_request',
           'HISTORY_STEPS']

HISTORY_STEPS = 2000
"""Steps of measurement and input the delay diagnosis reads at a hand-over (0.2 s)."""
URAD_PER_RAD = 1e6


def retune_request(values: Mapping[str, Any], changed: Sequence[str], mvstc_config
                   ) -> Tuple[List[PidGains], dict]:
    """(PID gains per axis, MVSTC's changed settings by field name) of a live retune,
    refusing a switch to open loop and checking every setting against ``mvstc_config``'s
    rules, so nothing changes unless all of it can (one check for the reference and the
    compiled law)."""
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


class SupervisedController:
    """MVSTC or PID, with the guard: a :class:`~pos_controller.law.ControlLaw`."""

    def __init__(self, mvstc: Mvstc, pid: IndependentPid, guard: GuardConfig,
                 law: str = 'mvstc'):
        self.mvstc = mvstc
        self.pid = pid
        self.guard = guard
        self.selected = law
        self.fallen_back = False
        self.health = HEALTH_OK
        self.events: List[Tuple[str, str]] = []
        self.defence = SampleDefence(len(self.term_layout.split(',')))
        self._error_run = 0
        self._saturated_run = 0
        self._handback_offset = np.zeros(2)
        self._was_active = self.active
        self._last_u = np.zeros(2)
        # The fallback: the PID's gains as configured (scheduled down at a hand-over), the
        # hold, the last input applied while healthy, and the recent record the delay
        # diagnosis reads (measurement [µrad], applied input [V] per step, a ring).
        self.configured_gains = tuple(axis.gains for axis in pid.axes)
        self.holding = False
        self._safe_u = np.zeros(2)
        self._safe_theta = mvstc.theta.copy()
        self._trip_reason = None
        self._history = np.zeros((HISTORY_STEPS, 4))
        self._history_count = 0
        ts = mvstc.sample_period_s
        self._handback_decay = (float(np.exp(-ts / guard.handback_s))
                                if guard.handback_s > 0 else 0.0)

    @property
    def active(self) -> str:
        """'mvstc', 'pid', or 'hold' (fallen back with no PID stable on MVSTC's model)."""
        if self.fallen_back and self.holding:
            return 'hold'
        return 'pid' if self.fallen_back or self.selected == 'pid' else 'mvstc'

    @property
    def source(self) -> int:
        return {'pid': SOURCE_PID, 'mvstc': SOURCE_MVSTC, 'hold': SOURCE_OPEN_LOOP}[self.active]

    @property
    def b0(self) -> np.ndarray:
        """MVSTC's current B0 (2×2, µrad/V)."""
        return self.mvstc.b0

    @property
    def term_layout(self) -> str:
        return self.mvstc.term_layout + ',p_x,i_x,d_x,p_y,i_y,d_y'

    def select(self, law: str) -> None:
        """Operator's choice ('mvstc' or 'pid'); choosing MVSTC again clears a fallback."""
        if law != self.selected or (law == 'mvstc' and self.fallen_back):
            self.events.append(('law_switch', f'control law {self.active} -> {law} '
                                              '(operator)'))
        self.selected = law
        if law == 'mvstc':
            self.fallen_back = False
            self.holding = False
            self._error_run = self._saturated_run = 0
            for axis, gains in zip(self.pid.axes, self.configured_gains, strict=True):
                axis.retune(gains)

    def _check(self, demand: np.ndarray) -> None:
        g = self.guard
        error = np.max(np.abs(self.mvstc.prediction_error))
        self._error_run = self._error_run + 1 if error > g.max_prediction_error_urad else 0
        limit = self.mvstc.config.u_limit_v
        self._saturated_run = (self._saturated_run + 1
                               if np.any(np.abs(demand) > limit) else 0)
        reason = None
        if not (np.all(np.isfinite(self.mvstc.theta)) and np.all(np.isfinite(demand))):
            reason = 'non-finite estimate or input'
        elif self._error_run >= g.error_steps:
            reason = (f'prediction error {error:.1f} urad above '
                      f'{g.max_prediction_error_urad:g} urad for {g.error_steps} steps')
        elif self.mvstc.last_parameter_change > g.max_parameter_jump:
            reason = (f'parameters jumped by {100 * self.mvstc.last_parameter_change:.0f} % '
                      'in one step')
        elif self._saturated_run >= g.saturated_steps:
            reason = f'input saturated for {g.saturated_steps} steps'
        if reason is not None and g.enabled and self.active == 'mvstc':
            # This step holds the last healthy input; the next one is the scheduled PID's
            # or still the hold (see _hand_over).
            self.fallen_back = True
            self.holding = True
            self._trip_reason = reason
        if self.fallen_back:
            self.health = HEALTH_FALLBACK
        elif self._error_run or self._saturated_run:
            self.health = HEALTH_DEGRADED
        else:
            self.health = HEALTH_OK

    def update(self, reference_rad, measured_rad) -> LawOutput:
        """Return (u (2,) [V], saturated (2,), terms) like every law; a non-finite sample
        is ignored, the last input held (:class:`~pos_controller.law.SampleDefence`): no
        estimator, guard or PID sees it."""
        held = self.defence.held(reference_rad, measured_rad, self.events)
        if held is not None:
            return held
        proposal = self.mvstc.begin(reference_rad, measured_rad)
        self.events.extend(self.mvstc.take_events())
        demand = proposal.demand_v
        self._check(demand)
        u_pid, saturated_pid, pid_terms = self.pid.update(reference_rad, measured_rad)
        if self.active == 'hold':
            u, saturated = self._safe_u.copy(), [False, False]
            self.pid.track(u)
        elif self.active == 'mvstc' and np.all(np.isfinite(demand)):
            if self._was_active == 'pid':
                self._handback_offset = self._last_u - demand
            demand = demand + self._handback_offset
            self._handback_offset *= self._handback_decay
            limit = self.mvstc.config.u_limit_v
            u = np.clip(demand, -limit, limit)
            saturated = list(np.abs(demand) > limit)
            self.pid.track(u)
        else:
            u, saturated = u_pid, saturated_pid
        prediction = self.mvstc.finish(u, proposal)
        self._was_active = self.active
        self._last_u = np.array(u, dtype=float)
        if self.health == HEALTH_OK:
            self._safe_u = self._last_u.copy()
            self._safe_theta = self.mvstc.theta.copy()
        self._remember(measured_rad, self._last_u)
        if self._trip_reason is not None:
            self._hand_over(self._trip_reason)
            self._trip_reason = None
        return self.defence.remember(LawOutput(u, saturated, np.concatenate([
            prediction, proposal.minimum_variance_v, pid_terms])))

    def take_events(self) -> List[Tuple[str, str]]:
        events, self.events = self.events, []
        return events

    def _remember(self, measured_rad, applied_v: np.ndarray) -> None:
        row = self._history_count % HISTORY_STEPS
        measured = np.asarray(measured_rad, dtype=float) * URAD_PER_RAD
        self._history[row, 0], self._history[row, 1] = measured[0], measured[1]
        self._history[row, 2], self._history[row, 3] = applied_v[0], applied_v[1]
        self._history_count += 1

    def recent_history(self) -> np.ndarray:
        """The last steps' (measurement x, y [µrad], applied input x, y [V]), oldest first."""
        return ordered_history(self._history, self._history_count)

    def _hand_over(self, reason: str) -> None:
        self.events.extend(hand_over(self, reason, self._safe_theta, self.mvstc.delay,
                                     self.configured_gains, self.mvstc.sample_period_s,
                                     self.recent_history(), self._safe_u))

    def schedule(self, scheduled: Optional[ScheduledGains]) -> None:
        """Take the hand-over's decision: the scheduled PID, or (None) the hold."""
        self.holding = scheduled is None
        if scheduled is not None:
            for axis, gains in zip(self.pid.axes, scheduled.gains, strict=True):
                axis.retune(gains)

    def estimates(self) -> Estimates:
        return self.mvstc.estimates()

    def estimates_into(self, out: np.ndarray) -> None:
        self.mvstc.estimates_into(out)

    def retune(self, values: Mapping[str, Any], changed: Sequence[str]) -> None:
        """``control_law`` (pid ↔ mvstc, bumpless), the PID gains and MVSTC's retunable
        settings while running; everything is checked before anything changes."""
        gains, mvstc_changes = retune_request(values, changed, self.mvstc.config)
        if 'control_law' in changed:
            self.select(values['control_law'])
        for axis, axis_gains in zip(self.pid.axes, gains, strict=True):
            axis.retune(axis_gains)
        self.configured_gains = tuple(gains)
        if mvstc_changes:
            self.mvstc.retune(**mvstc_changes)
