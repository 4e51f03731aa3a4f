"""Independent-axis PID with output saturation, anti-windup and a filtered derivative.

Discrete law for one axis at period Ts, error e(k) = r(k+1) − y(k) (the controller at step
k aims at the reference of step k+1)::

    P(k) = Kp e(k)
    D(k) = α D(k−1) − Kd (1 − α) (y(k) − y(k−1)) / Ts,      α = τ / (τ + Ts)
    I(k) = I(k−1) + Ki Ts e(k), clamped so that P + I + D does not pass ±u_limit in the
           direction of e(k) (it may still move back from the limit)
    v(k) = P(k) + I(k) + D(k)
    u(k) = clip(v(k), −u_limit, +u_limit)

The derivative acts on the measurement, not the error, so a reference jump (the circle of
Eq. 38 starts with 600 µrad on y) gives no derivative kick; it is the backward-Euler form of
Kd s / (τ s + 1). Anti-windup is integrator clamping: the integrator fills up to the value
that puts the output at its limit and stops there, so when the error reverses after a long
saturation the output leaves the limit at once.

Units: error in rad, output in V, so Kp [V/rad], Ki [V/(rad·s)], Kd [V·s/rad], τ [s].

The step is one numba kernel (:func:`pid_update`, inlined into the laws' steps;
:func:`law_step` is the PID alone, for a compiled loop). Its state is a :class:`PidState`
of structured arrays read by name; the gains are double-buffered (``params`` (2,), slot
``control['active']``): a live change is written into the other slot and taken at the
start of the next step (:func:`pos_controller.law.live_parameters`).
"""

from dataclasses import dataclass, replace
from typing import Any, Dict, List, Mapping, NamedTuple, Sequence, Tuple

import numpy as np
from numba import njit

from pos_common.errors import ConfigError
from pos_common.message_constants import HEALTH_OK, SOURCE_PID
from pos_common.param_spec import check_fields
from pos_controller.errors import ControllerConfigError
from pos_controller.law import (CompiledStep, SampleDefence, WithoutEstimator, live_parameters,
                                new_control, pending_slot, request)
from pos_controller.parameters import PARAMETERS
from pos_controller.safety import safety_step

__all__ = ['PidGains', 'IndependentPid', 'PidState', 'PID_TERM_LAYOUT', 'PID_GAIN_FIELDS',
           'PID_AXIS', 'PID_GAINS', 'pid_update', 'law_step', 'safe_law_step',
           'check_pid_settings',
           'write_gains']

PID_TERM_LAYOUT = 'p_x,i_x,d_x,p_y,i_y,d_y'

PID_AXIS = np.dtype([('integral', np.float64), ('derivative', np.float64),
                     ('previous', np.float64), ('has_previous', np.bool_),
                     ('others', np.float64)], align=True)
"""One axis's state: I(k) [V], D(k) [V], y(k−1) [rad] (once there is one) and P + D of the
last step [V] (what the integrator takes when another law drives: bumpless)."""
PID_GAINS = [('kp', np.float64, (2,)), ('ki', np.float64, (2,)), ('kd', np.float64, (2,)),
             ('alpha', np.float64, (2,))]
"""The gains per axis (x, y) as the kernel reads them: Kp, Ki, Kd and α = τ / (τ + Ts)."""
PID_PARAMETERS = np.dtype(PID_GAINS, align=True)
PID_SETTINGS = np.dtype([('ts', np.float64), ('u_limit', np.float64)], align=True)


class PidState(NamedTuple):
    """The PID's state: ``axes`` (2,) PID_AXIS, ``params`` (2,) PID_PARAMETERS (the double
    buffer), ``control`` (1,) :data:`~pos_controller.law.CONTROL`, ``settings`` (1,)
    PID_SETTINGS (Ts [s], u_limit [V])."""

    axes: np.ndarray
    params: np.ndarray
    control: np.ndarray
    settings: np.ndarray


@dataclass(frozen=True)
class PidGains:
    """Gains of one axis.

    Attributes
    ----------
    kp_v_per_rad : float >= 0
    ki_v_per_rad_s : float >= 0
    kd_v_s_per_rad : float >= 0
    derivative_filter_s : float >= 0
        Time constant τ of the derivative's low-pass [s]; 0 means none.
    """

    kp_v_per_rad: float
    ki_v_per_rad_s: float
    kd_v_s_per_rad: float
    derivative_filter_s: float

    def __post_init__(self):
        # Both axes' gains have the same ranges; the error names the field.
        check_fields(self, {name: replace(PARAMETERS[f'pid_x.{name}'], name=name)
                            for name in PID_GAIN_FIELDS}, ControllerConfigError)

    @classmethod
    def from_values(cls, values: Mapping[str, Any], axis: str) -> 'PidGains':
        """The gains of ``axis`` ('x' or 'y') from the controller's parameter values."""
        return cls(*(values[f'pid_{axis}.{name}'] for name in PID_GAIN_FIELDS))

    def parameter_values(self, axis: str) -> Dict[str, float]:
        """The parameters ``pid_<axis>.*`` holding these gains (the inverse of
        :meth:`from_values`)."""
        return {f'pid_{axis}.{name}': float(getattr(self, name)) for name in PID_GAIN_FIELDS}


PID_GAIN_FIELDS = ('kp_v_per_rad', 'ki_v_per_rad_s', 'kd_v_s_per_rad', 'derivative_filter_s')
"""PidGains fields, named as the parameters ``pid_<axis>.<field>``."""


def check_pid_settings(sample_period_s: float, u_limit_v: float) -> None:
    """Raise ControllerConfigError unless Ts > 0 and u_limit > 0."""
    if not sample_period_s > 0:
        raise ControllerConfigError(
            f'sample_period_s = {sample_period_s!r}: must be > 0 s')
    if not u_limit_v > 0:
        raise ControllerConfigError(f"parameter 'u_limit_v' = {u_limit_v!r}: must be > 0 V")


def write_gains(slot: np.void, gains: Sequence[PidGains], sample_period_s: float) -> None:
    """Both axes' gains into a parameters record (a slot of a double buffer)."""
    for axis, axis_gains in enumerate(gains):
        tau = axis_gains.derivative_filter_s
        slot['kp'][axis] = axis_gains.kp_v_per_rad
        slot['ki'][axis] = axis_gains.ki_v_per_rad_s
        slot['kd'][axis] = axis_gains.kd_v_s_per_rad
        slot['alpha'][axis] = tau / (tau + sample_period_s)


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _pid_axis(state, gains, axis, ts, limit, reference, measurement, terms, at):
    error = reference - measurement
    proportional = gains.kp[axis] * error
    if not state.has_previous:
        state.previous = measurement
        state.has_previous = True
    rate = (measurement - state.previous) / ts
    alpha = gains.alpha[axis]
    state.derivative = alpha * state.derivative - gains.kd[axis] * (1.0 - alpha) * rate
    state.previous = measurement
    candidate = state.integral + gains.ki[axis] * ts * error
    others = proportional + state.derivative
    demand = others + candidate
    if demand > limit and error > 0:
        candidate = max(state.integral, limit - others)
    elif demand < -limit and error < 0:
        candidate = min(state.integral, -limit - others)
    state.integral = candidate
    state.others = others
    u = min(max(others + candidate, -limit), limit)
    terms[at] = proportional
    terms[at + 1] = candidate
    terms[at + 2] = state.derivative
    return u, abs(demand) > limit


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def pid_update(axes, gains, ts, limit, reference, measured, u, saturated, terms, at):
    """Both axes (``axes`` (2,) PID_AXIS; ``gains`` a record with PID_GAINS' fields): u (2,)
    [V], saturated (2,), terms[at:at+6] (P, I, D per axis [V])."""
    for axis in range(2):
        u[axis], saturated[axis] = _pid_axis(axes[axis], gains, axis, ts, limit,
                                             reference[axis], measured[axis], terms,
                                             at + 3 * axis)


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def law_step(reference_rad, measured_rad, state, u_out, saturated_out, terms_out):
    """One step of the PID alone: r(k+1), y(k) (2,) [rad] → u_out (2,) [V], saturated_out
    (2,), terms_out (6,) [V] in PID_TERM_LAYOUT; a pending change of gains lands first."""
    gains = live_parameters(state.params, state.control)
    settings = state.settings[0]
    pid_update(state.axes, gains, settings.ts, settings.u_limit, reference_rad, measured_rad,
               u_out, saturated_out, terms_out, 0)


@njit(cache=True, nogil=True, error_model='numpy')
def safe_law_step(reference_rad, measured_rad, state, u_out, saturated_out, terms_out,
                  safety, applied):
    """:func:`law_step` and the safety step in one call (what a node steps): u_out is
    the law's drive, ``applied`` (2,) [V] the stage's; True at the step the safety step
    trips."""
    law_step(reference_rad, measured_rad, state, u_out, saturated_out, terms_out)
    return safety_step(measured_rad, u_out, safety, applied)


def pid_state(gains: Sequence[PidGains], sample_period_s: float, u_limit_v: float
              ) -> PidState:
    """A PID's state before its first step."""
    check_pid_settings(sample_period_s, u_limit_v)
    params = np.zeros(2, PID_PARAMETERS)
    write_gains(params[0], gains, sample_period_s)
    settings = np.zeros(1, PID_SETTINGS)
    settings[0] = (sample_period_s, u_limit_v)
    return PidState(np.zeros(2, PID_AXIS), params, new_control(), settings)


class IndependentPid(CompiledStep, WithoutEstimator):
    """The paper's baseline: one PID per axis, cross-coupling left as a disturbance.

    A :class:`~pos_controller.law.ControlLaw`; its gains can be retuned while running.
    """

    law_step = staticmethod(law_step)
    safe_law_step = staticmethod(safe_law_step)

    source = SOURCE_PID
    health = HEALTH_OK
    term_layout = PID_TERM_LAYOUT

    def __init__(self, gains_x: PidGains, gains_y: PidGains, sample_period_s: float,
                 u_limit_v: float = 5.0):
        self.gains = (gains_x, gains_y)
        self.sample_period_s = sample_period_s
        self.state = pid_state(self.gains, sample_period_s, u_limit_v)
        self._u, self._saturated = np.empty(2), np.zeros(2, dtype=np.bool_)
        self._terms = np.empty(6)
        self.defence = SampleDefence(len(PID_TERM_LAYOUT.split(',')))
        self.events: List[Tuple[str, str]] = []

    @property
    def u_limit_v(self) -> float:
        return float(self.state.settings[0]['u_limit'])

    def retune(self, values: Mapping[str, Any], changed: Sequence[str]) -> None:
        """New PID gains (``pid_<axis>.*``) while running, from the next step on; the
        integrators keep their values.

        ``control_law`` cannot change: a plain PID run has no MVSTC to switch to.
        """
        if 'control_law' in changed and values['control_law'] != 'pid':
            raise ConfigError(f"parameter 'control_law' = {values['control_law']!r}: this run "
                              "has the plain PID, which cannot switch laws; run with "
                              "'switchable: true' in the experiment (controller parameter "
                              "'switchable') to switch while running")
        self.gains = tuple(PidGains.from_values(values, axis) for axis in 'xy')
        write_gains(pending_slot(self.state.params, self.state.control), self.gains,
                    self.sample_period_s)
        request(self.state.control)
