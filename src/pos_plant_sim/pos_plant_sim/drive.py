"""The drive chain: control signal → high-voltage amplifier → push-pull PZT stacks.

For each axis, the control signal u [V] is saturated to [−u_limit, +u_limit] and amplified
by the high-voltage amplifier (gain G_amp, 10 in the paper; optionally a first-order
bandwidth and a slew-rate limit on its output swing s). The swing drives the two stacks of
that axis push-pull (FM-1/FM-2 tilt about x, FM-3/FM-4 about y)::

    V_plus  = V_bias + s        V_minus = V_bias − s        each limited to [0, V_max]

Each stack's centred voltage v = V − V_bias passes through its hysteresis h(v)
(:mod:`pos_plant_sim.hysteresis`) and, optionally, creep c(·) (:class:`Creep`). The stage's
dynamics (Eq. 27) are identified from u, so the effective input that drives them is the
differential stack elongation mapped back to u::

    u_eff = (c(h(v_plus)) − c(h(v_minus))) / (2 G_amp)

which equals the saturated u while no limit is hit, hysteresis is 'none' and creep is off.
"""

import math
from dataclasses import dataclass, field

import numpy as np

from pos_common.ordered import row_sums
from pos_common.param_spec import parameter_fields
from pos_plant_sim.errors import StageConfigError
from pos_plant_sim.hysteresis import HysteresisConfig, make_hysteresis
from pos_plant_sim.parameters import HYSTERESIS_MODELS, PARAMETERS

__all__ = ['DriveConfig', 'DriveChain', 'CreepConfig', 'Creep', 'HYSTERESIS_MODELS']


@dataclass(frozen=True)
@parameter_fields(PARAMETERS, prefix='creep_', error=StageConfigError)
class CreepConfig:
    """PZT creep: a slow logarithmic drift after a step, off when ``per_decade`` is 0.

    Defaults and ranges come from the parameters ``creep_*``
    (:mod:`pos_plant_sim.parameters`).

    Realised as ``2 × decades + 1`` first-order lags with time constants log-spaced from
    ``min_time_s`` to ``max_time_s``, weighted by the trapezoid rule over log10 τ (half
    weight at both ends): the drift Σ w_i (1 − e^{−t/τ_i}) is then the quadrature of
    per_decade ∫ (1 − e^{−t/τ}) d log10 τ over [min, max]. After a step Δh at t = 0 the
    elongation grows as Δh (1 + per_decade · log10(t / min_time_s) + c) for
    min_time_s ≪ t ≪ max_time_s (the classic piezo creep law), and settles at exactly
    Δh (1 + per_decade · log10(max/min)).

    Attributes
    ----------
    per_decade : float >= 0
        Drift per decade of time, as a fraction of the step (0.01–0.02 is typical).
    min_time_s, max_time_s : float, 0 < min < max
        Range of time over which the drift is logarithmic [s].
    """

    per_decade: float
    min_time_s: float
    max_time_s: float

    def __post_init__(self):
        if not self.min_time_s < self.max_time_s:
            raise StageConfigError(
                f'creep min_time_s = {self.min_time_s!r}, max_time_s = {self.max_time_s!r}: '
                'need 0 < min_time_s < max_time_s')


class Creep:
    """Creep lags per stack (see :class:`CreepConfig`); centred voltage in and out [V]."""

    def __init__(self, config: CreepConfig, sample_period_s: float, stacks: int = 4):
        decades = math.log10(config.max_time_s / config.min_time_s)
        count = max(2, int(round(2 * decades)) + 1)
        low, high = math.log10(config.min_time_s), math.log10(config.max_time_s)
        # math (glibc), not numpy's pow and exp, whose SIMD code is chosen by CPU.
        self.time_constants_s = np.array([10.0 ** (low + (high - low) * i / (count - 1))
                                          for i in range(count)])
        per_lag = (count - 1) / decades   # lags per decade
        self.weight = config.per_decade / per_lag   # inner lags; the two end lags get half
        self.decay = np.array([math.exp(-sample_period_s / tau) for tau in self.time_constants_s])
        self.lags = np.zeros((stacks, count))
        self.enabled = config.per_decade > 0

    def apply(self, h: np.ndarray) -> np.ndarray:
        if not self.enabled:
            return h
        lags = self.lags
        out = h + self.weight * (row_sums(lags) - 0.5 * lags[:, 0] - 0.5 * lags[:, -1])
        # ZOH update of each lag towards h over the coming step.
        self.lags[:] = h[:, None] + (self.lags - h[:, None]) * self.decay
        return out


@dataclass(frozen=True)
@parameter_fields(PARAMETERS, error=StageConfigError)
class DriveConfig:
    """Drive-chain settings.

    Defaults and ranges come from the parameters of the same names
    (:mod:`pos_plant_sim.parameters`).

    Attributes
    ----------
    u_limit_v : float > 0
        Saturation of the control signal per axis [V] (the suite's range is ±5 V).
    amplifier_gain : float > 0
        High-voltage amplifier gain [V/V].
    amplifier_bandwidth_hz : float >= 0
        First-order bandwidth of the amplifier [Hz]; 0 = ideal.
    amplifier_slew_rate_v_per_s : float >= 0
        Largest rate of change of the amplifier's swing [V/s]; 0 = unlimited.
    bias_voltage_v : float
        Stack bias voltage V_bias [V].
    stack_voltage_max_v : float > 0
        Upper limit of each stack's voltage [V]; the lower limit is 0 V.
    hysteresis : HysteresisConfig
    creep : CreepConfig
    """

    u_limit_v: float
    amplifier_gain: float
    amplifier_bandwidth_hz: float
    amplifier_slew_rate_v_per_s: float
    bias_voltage_v: float
    stack_voltage_max_v: float
    hysteresis: HysteresisConfig = field(default_factory=HysteresisConfig)
    creep: CreepConfig = field(default_factory=CreepConfig)

    def __post_init__(self):
        if not self.bias_voltage_v <= self.stack_voltage_max_v:
            raise StageConfigError(
                f'bias_voltage_v = {self.bias_voltage_v!r}: must be in '
                f'[0, stack_voltage_max_v = {self.stack_voltage_max_v:g}] V')

    @property
    def stroke_v(self) -> float:
        """Centred stack voltage at full stroke, G_amp · u_limit [V]."""
        return self.amplifier_gain * self.u_limit_v


class DriveChain:
    """Maps the control signal to stack voltages and to the effective plant input."""

    def __init__(self, config: DriveConfig, sample_period_s: float = 1e-4):
        self.config = config
        self.sample_period_s = sample_period_s
        self.hysteresis = make_hysteresis(config.hysteresis, config.stroke_v)
        self.creep = Creep(config.creep, sample_period_s)
        bandwidth = config.amplifier_bandwidth_hz
        self._lowpass = (1.0 - math.exp(-2 * math.pi * bandwidth * sample_period_s)
                         if bandwidth > 0 else 1.0)
        self._max_swing_step = (config.amplifier_slew_rate_v_per_s * sample_period_s
                                if config.amplifier_slew_rate_v_per_s > 0 else math.inf)
        self.swing_v = np.zeros(2)
        self.stack_voltage_v = np.full(4, config.bias_voltage_v)

    @property
    def hysteresis_state(self) -> np.ndarray:
        """Flattened hysteresis state (empty without hysteresis); see ``hysteresis_layout``."""
        return self.hysteresis.state

    @property
    def hysteresis_layout(self) -> str:
        return self.hysteresis.layout

    def saturate(self, u_v: np.ndarray) -> np.ndarray:
        """Control signal clipped to ±u_limit_v [V]."""
        limit = self.config.u_limit_v
        return np.clip(u_v, -limit, limit)

    def apply(self, u_v: np.ndarray) -> np.ndarray:
        """Drive the stacks with control signal ``u_v`` (2,) [V]; return u_eff (2,) [V]."""
        c = self.config
        target = c.amplifier_gain * self.saturate(np.asarray(u_v, dtype=float))
        change = self._lowpass * (target - self.swing_v)
        self.swing_v = self.swing_v + np.clip(change, -self._max_swing_step,
                                              self._max_swing_step)
        swing = self.swing_v
        # FM-1, FM-2 (axis x), FM-3, FM-4 (axis y): push-pull about the bias.
        volts = c.bias_voltage_v + np.array([swing[0], -swing[0], swing[1], -swing[1]])
        np.clip(volts, 0.0, c.stack_voltage_max_v, out=volts)
        self.stack_voltage_v[:] = volts
        elongation = self.creep.apply(self.hysteresis.apply(volts - c.bias_voltage_v))
        return np.array([elongation[0] - elongation[1],
                         elongation[2] - elongation[3]]) / (2 * c.amplifier_gain)
