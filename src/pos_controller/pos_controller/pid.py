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
"""

from dataclasses import dataclass, replace
from typing import Any, Dict, List, Mapping, Sequence, Tuple

import numpy as np

from pos_common.errors import ConfigError
from pos_common.message_constants import HEALTH_OK, SOURCE_PID
from pos_common.param_spec import check_fields
from pos_controller.errors import ControllerConfigError
from pos_controller.law import LawOutput, SampleDefence
from pos_controller.parameters import PARAMETERS

__all__ = ['PidGains', 'AxisPid', 'IndependentPid', 'PID_TERM_LAYOUT', 'PID_GAIN_FIELDS']

PID_TERM_LAYOUT = 'p_x,i_x,d_x,p_y,i_y,d_y'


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


class AxisPid:
    """One axis of the PID (see module docstring)."""

    def __init__(self, gains: PidGains, sample_period_s: float, u_limit_v: float):
        if not sample_period_s > 0:
            raise ControllerConfigError(
                f'sample_period_s = {sample_period_s!r}: must be > 0 s')
        if not u_limit_v > 0:
            raise ControllerConfigError(f"parameter 'u_limit_v' = {u_limit_v!r}: must be > 0 V")
        self.gains = gains
        self.ts = sample_period_s
        self.u_limit_v = u_limit_v
        tau = gains.derivative_filter_s
        self.alpha = tau / (tau + sample_period_s)
        self.integral_v = 0.0
        self.derivative_v = 0.0
        self.previous_measurement_rad = None
        self._others_v = 0.0   # P + D of the last update [V]

    def retune(self, gains: PidGains) -> None:
        """New gains while running; the integrator keeps its value (no bump)."""
        self.gains = gains
        tau = gains.derivative_filter_s
        self.alpha = tau / (tau + self.ts)

    def track(self, applied_v: float) -> None:
        """After ``update``: another law drove the stage with ``applied_v`` [V] this step.

        The integrator takes the value that would have produced it, so handing the stage to
        this PID later is bumpless.
        """
        self.integral_v = float(applied_v) - self._others_v

    def update(self, reference_rad: float, measurement_rad: float
               ) -> Tuple[float, bool, Tuple[float, float, float]]:
        """One step; return (u [V], saturated, (P, I, D) [V])."""
        g = self.gains
        error = reference_rad - measurement_rad
        proportional = g.kp_v_per_rad * error
        if self.previous_measurement_rad is None:
            self.previous_measurement_rad = measurement_rad
        rate = (measurement_rad - self.previous_measurement_rad) / self.ts
        self.derivative_v = (self.alpha * self.derivative_v
                             - g.kd_v_s_per_rad * (1.0 - self.alpha) * rate)
        self.previous_measurement_rad = measurement_rad

        candidate = self.integral_v + g.ki_v_per_rad_s * self.ts * error
        others = proportional + self.derivative_v
        demand = others + candidate
        if demand > self.u_limit_v and error > 0:
            candidate = max(self.integral_v, self.u_limit_v - others)
        elif demand < -self.u_limit_v and error < 0:
            candidate = min(self.integral_v, -self.u_limit_v - others)
        self.integral_v = candidate
        self._others_v = others
        unsaturated = others + candidate
        u = min(max(unsaturated, -self.u_limit_v), self.u_limit_v)
        saturated = abs(demand) > self.u_limit_v
        return u, saturated, (proportional, self.integral_v, self.derivative_v)


class IndependentPid:
    """The paper's baseline: one AxisPid per axis, cross-coupling left as a disturbance.

    A :class:`~pos_controller.law.ControlLaw`; its gains can be retuned while running.
    """

    source = SOURCE_PID
    health = HEALTH_OK
    term_layout = PID_TERM_LAYOUT

    def __init__(self, gains_x: PidGains, gains_y: PidGains, sample_period_s: float,
                 u_limit_v: float = 5.0):
        self.axes = (AxisPid(gains_x, sample_period_s, u_limit_v),
                     AxisPid(gains_y, sample_period_s, u_limit_v))
        self.defence = SampleDefence(len(PID_TERM_LAYOUT.split(',')))
        self.events: List[Tuple[str, str]] = []

    def track(self, applied_v) -> None:
        """Another law applied ``applied_v`` (2,) [V] this step (see AxisPid.track)."""
        for axis, value in zip(self.axes, applied_v, strict=True):
            axis.track(value)

    def update(self, reference_rad, measurement_rad) -> LawOutput:
        """Return (u (2,) [V], saturated (2,) bool, terms (6,) [V] in PID_TERM_LAYOUT); a
        non-finite sample is ignored (:class:`~pos_controller.law.SampleDefence`)."""
        held = self.defence.held(reference_rad, measurement_rad, self.events)
        if held is not None:
            return held
        u = np.empty(2)
        saturated = [False, False]
        terms = []
        for i, axis in enumerate(self.axes):
            u[i], saturated[i], axis_terms = axis.update(float(reference_rad[i]),
                                                         float(measurement_rad[i]))
            terms.extend(axis_terms)
        return self.defence.remember(LawOutput(u, saturated, np.array(terms)))

    def take_events(self) -> List[Tuple[str, str]]:
        events, self.events = self.events, []
        return events

    def estimates(self):
        return None

    def estimates_into(self, out) -> None:
        raise TypeError('the PID has no estimator (its estimates() is None)')

    def retune(self, values: Mapping[str, Any], changed: Sequence[str]) -> None:
        """New PID gains (``pid_<axis>.*``) while running; the integrators keep their values.

        ``control_law`` cannot change: a plain PID run has no MVSTC to switch to.
        """
        if 'control_law' in changed and values['control_law'] != 'pid':
            raise ConfigError(f"parameter 'control_law' = {values['control_law']!r}: this run "
                              "has the plain PID, which cannot switch laws; run with "
                              "'switchable: true' in the experiment (controller parameter "
                              "'switchable') to switch while running")
        gains = [PidGains.from_values(values, axis) for axis in 'xy']
        for axis, axis_gains in zip(self.axes, gains, strict=True):
            axis.retune(axis_gains)
