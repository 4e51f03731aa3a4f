"""Independent-axis PID with output saturation, anti-windup and a filtered derivative.

Discrete law for one axis at period Ts, error e(k) = r(k+1) − y(k) (the controller at step
k aims at the reference of step k+1)::

    P(k) = Kp e(k)
    D(k) = α D(k−1) − Kd (1 − α) (y(k) − y(k−1)) / Ts,      α = τ / (τ + Ts)
    I(k) = I(k−1) + Ki Ts e(k), clamped so that P + I + D does not pass ±u_limit in the
           direction of e(k) (it may still move back from the limit)
    v(k) = P(k) + I(k) + D(k)
    w(k) = N(z) v(k)                       (the notch, if configured; else w = v)
    u(k) = clip(w(k), −u_limit, +u_limit)

The derivative acts on the measurement, not the error, so a reference jump (the circle of
Eq. 38 starts with 600 µrad on y) gives no derivative kick; it is the backward-Euler form of
Kd s / (τ s + 1). Anti-windup is integrator clamping: the integrator fills up to the value
that puts the output at its limit and stops there, so when the error reverses after a long
saturation the output leaves the limit at once.

The notch (off unless ``notch_frequency_hz`` > 0) is the second-order filter
N(s) = (s² + 2 ζz ω s + ω²) / (s² + 2 ζp ω s + ω²), ω = 2π f_n, on the PID's output v,
discretised by Tustin's rule with the frequency prewarped to f_n (s = c (z − 1)/(z + 1),
c = ω / tan(ω Ts / 2)), so the digital notch has its depth ζz/ζp exactly at f_n and gain 1 at
DC; stepped as a biquad in transposed direct form II (two states per axis). On the output,
not the error: a filter of the measurement would have the loop track N·y, a phase-shifted
circle. It gain-stabilises the 710 Hz mode so a drive delay cannot turn it unstable
(docs/latency.md). The integrator's clamp still reads v; the saturation flag is set when
v or w passes the limit. A notch switched on while running (the parameters are live)
starts from zero states: the output steps by (b0 − 1)·v once, then follows N. Under MVSTC's
supervisor the PID steps every step (its integrator tracking MVSTC's input), so its notch
has filtered that input when the guard hands over.

Units: error in rad, output in V, so Kp [V/rad], Ki [V/(rad·s)], Kd [V·s/rad], τ [s];
the notch's f_n [Hz] and dampings ζz, ζp [1].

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
           'check_pid_settings', 'notch_coefficients',
           'write_gains']

PID_TERM_LAYOUT = 'p_x,i_x,d_x,p_y,i_y,d_y'

PID_AXIS = np.dtype([('integral', np.float64), ('derivative', np.float64),
                     ('previous', np.float64), ('has_previous', np.bool_),
                     ('others', np.float64), ('notch_1', np.float64),
                     ('notch_2', np.float64)], align=True)
"""One axis's state: I(k) [V], D(k) [V], y(k−1) [rad] (once there is one), P + D of the
last step [V] (what the integrator takes when another law drives: bumpless) and the notch's
two biquad states [V]."""
PID_GAINS = [('kp', np.float64, (2,)), ('ki', np.float64, (2,)), ('kd', np.float64, (2,)),
             ('alpha', np.float64, (2,)), ('notch', np.uint8, (2,)),
             ('notch_b0', np.float64, (2,)), ('notch_b1', np.float64, (2,)),
             ('notch_b2', np.float64, (2,)), ('notch_a1', np.float64, (2,)),
             ('notch_a2', np.float64, (2,))]
"""The gains per axis (x, y) as the kernel reads them: Kp, Ki, Kd, α = τ / (τ + Ts), whether
the notch is on (1) and its biquad (b0 + b1 z⁻¹ + b2 z⁻²) / (1 + a1 z⁻¹ + a2 z⁻²)."""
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
    notch_frequency_hz : float >= 0
        The notch's f_n [Hz], below Nyquist; 0 (the default) means no notch.
    notch_zero_damping : float >= 0
        ζz of the notch's zeros [1] (its depth at f_n is ζz / ζp).
    notch_pole_damping : float > 0
        ζp of the notch's poles [1] (its width).
    """

    kp_v_per_rad: float
    ki_v_per_rad_s: float
    kd_v_s_per_rad: float
    derivative_filter_s: float
    notch_frequency_hz: float = 0.0
    notch_zero_damping: float = 0.0
    notch_pole_damping: float = 1.0

    def __post_init__(self):
        # Both axes' gains have the same ranges; the error names the field.
        check_fields(self, {name: replace(PARAMETERS[f'pid_x.{name}'], name=name)
                            for name in PID_GAIN_FIELDS}, ControllerConfigError)

    @classmethod
    def from_values(cls, values: Mapping[str, Any], axis: str) -> 'PidGains':
        """The gains of ``axis`` ('x' or 'y') from the controller's parameter values."""
        return cls(*(values[f'pid_{axis}.{name}'] for name in PID_GAIN_FIELDS))

    def scaled(self, scale: float) -> 'PidGains':
        """These gains with Kp, Ki and Kd × ``scale`` (τ and the notch as they are)."""
        return replace(self, kp_v_per_rad=self.kp_v_per_rad * scale,
                       ki_v_per_rad_s=self.ki_v_per_rad_s * scale,
                       kd_v_s_per_rad=self.kd_v_s_per_rad * scale)

    def parameter_values(self, axis: str) -> Dict[str, float]:
        """The parameters ``pid_<axis>.*`` holding these gains (the inverse of
        :meth:`from_values`)."""
        return {f'pid_{axis}.{name}': float(getattr(self, name)) for name in PID_GAIN_FIELDS}


PID_GAIN_FIELDS = ('kp_v_per_rad', 'ki_v_per_rad_s', 'kd_v_s_per_rad', 'derivative_filter_s',
                   'notch_frequency_hz', 'notch_zero_damping', 'notch_pole_damping')
"""PidGains fields, named as the parameters ``pid_<axis>.<field>``."""


def notch_coefficients(gains: PidGains, sample_period_s: float
                       ) -> Tuple[float, float, float, float, float]:
    """(b0, b1, b2, a1, a2) of the notch of ``gains`` (module docstring: Tustin, prewarped to
    f_n; a0 = 1), or the identity (1, 0, 0, 0, 0) without one.

    Raises ControllerConfigError when f_n is not below the Nyquist frequency 1 / (2 Ts)."""
    frequency = gains.notch_frequency_hz
    if frequency == 0.0:
        return 1.0, 0.0, 0.0, 0.0, 0.0
    if not frequency < 0.5 / sample_period_s:
        raise ControllerConfigError(
            f'notch_frequency_hz = {frequency!r}: must be below the Nyquist frequency '
            f'{0.5 / sample_period_s:g} Hz (or 0 for none)')
    omega = 2.0 * np.pi * frequency
    c = omega / np.tan(omega * sample_period_s / 2.0)

    def quadratic(damping):    # c² (z−1)² + 2ζωc (z²−1) + ω² (z+1)², descending powers of z
        return (c * c + 2.0 * damping * omega * c + omega * omega, 2.0 * (omega * omega - c * c),
                c * c - 2.0 * damping * omega * c + omega * omega)

    n0, n1, n2 = quadratic(gains.notch_zero_damping)
    d0, d1, d2 = quadratic(gains.notch_pole_damping)
    return n0 / d0, n1 / d0, n2 / d0, d1 / d0, d2 / d0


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
        slot['notch'][axis] = 1 if axis_gains.notch_frequency_hz > 0.0 else 0
        (slot['notch_b0'][axis], slot['notch_b1'][axis], slot['notch_b2'][axis],
         slot['notch_a1'][axis], slot['notch_a2'][axis]) = notch_coefficients(axis_gains,
                                                                             sample_period_s)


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
    output = others + candidate
    saturated = abs(demand) > limit
    if gains.notch[axis]:
        v = output
        output = gains.notch_b0[axis] * v + state.notch_1
        state.notch_1 = gains.notch_b1[axis] * v - gains.notch_a1[axis] * output + state.notch_2
        state.notch_2 = gains.notch_b2[axis] * v - gains.notch_a2[axis] * output
        saturated = saturated or abs(output) > limit
    u = min(max(output, -limit), limit)
    terms[at] = proportional
    terms[at + 1] = candidate
    terms[at + 2] = state.derivative
    return u, saturated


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
