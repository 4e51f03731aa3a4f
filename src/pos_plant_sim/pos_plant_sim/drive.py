"""The drive chain: control signal → high-voltage amplifier → push-pull PZT stacks.

For each axis, the control signal u [V] is saturated to [−u_limit, +u_limit] and amplified
by the high-voltage amplifier (gain G_amp, 10 in the paper; optionally a first-order
bandwidth and a slew-rate limit on its output swing s). The swing drives the two stacks of
that axis push-pull (FM-1/FM-2 tilt about x, FM-3/FM-4 about y)::

    V_plus  = V_bias + s        V_minus = V_bias − s        each limited to [0, V_max]

Each stack's centred voltage v = V − V_bias passes through its hysteresis h(v)
(:mod:`pos_plant_sim.hysteresis`) and, optionally, creep c(·) (:class:`CreepConfig`). The stage's
dynamics (Eq. 27) are identified from u, so the effective input that drives them is the
differential stack elongation mapped back to u::

    u_eff = (c(h(v_plus)) − c(h(v_minus))) / (2 G_amp)

which equals the saturated u while no limit is hit, hysteresis is 'none' and creep is off.
"""

import math
from dataclasses import dataclass, field
from typing import Tuple

import numpy as np

from pos_common.param_spec import parameter_fields
from pos_plant_sim.errors import StageConfigError
from pos_plant_sim.hysteresis import HysteresisConfig
from pos_plant_sim.parameters import PARAMETERS

__all__ = ['DriveConfig', 'CreepConfig', 'creep_lags', 'amplifier_steps']


@dataclass(frozen=True)
@parameter_fields(PARAMETERS, prefix='creep_', error=StageConfigError)
class CreepConfig:
    """PZT creep: a slow logarithmic drift after a step, off when ``per_decade`` is 0 (the
    parameters ``creep_*``: meaning, units, default and range in :mod:`pos_plant_sim.parameters`).

    Realised as ``2 × decades + 1`` first-order lags with time constants log-spaced from
    ``min_time_s`` to ``max_time_s``, weighted by the trapezoid rule over log10 τ (half
    weight at both ends): the drift Σ w_i (1 − e^{−t/τ_i}) is then the quadrature of
    per_decade ∫ (1 − e^{−t/τ}) d log10 τ over [min, max]. After a step Δh at t = 0 the
    elongation grows as Δh (1 + per_decade · log10(t / min_time_s) + c) for
    min_time_s ≪ t ≪ max_time_s (the classic piezo creep law), and settles at exactly
    Δh (1 + per_decade · log10(max/min)).
    """

    per_decade: float
    min_time_s: float
    max_time_s: float

    def __post_init__(self):
        if not self.min_time_s < self.max_time_s:
            raise StageConfigError(
                f'creep min_time_s = {self.min_time_s!r}, max_time_s = {self.max_time_s!r}: '
                'need 0 < min_time_s < max_time_s')


def creep_lags(config: CreepConfig, sample_period_s: float) -> Tuple[np.ndarray, float]:
    """(e^{−Ts/τ_i} of each lag, the inner lags' weight; the two end lags get half)."""
    decades = math.log10(config.max_time_s / config.min_time_s)
    count = max(2, int(round(2 * decades)) + 1)
    low, high = math.log10(config.min_time_s), math.log10(config.max_time_s)
    # math (glibc), not numpy's pow and exp, whose SIMD code is chosen by CPU.
    time_constants_s = [10.0 ** (low + (high - low) * i / (count - 1)) for i in range(count)]
    per_lag = (count - 1) / decades   # lags per decade
    decay = np.array([math.exp(-sample_period_s / tau) for tau in time_constants_s])
    return decay, config.per_decade / per_lag


@dataclass(frozen=True)
@parameter_fields(PARAMETERS, error=StageConfigError)
class DriveConfig:
    """Drive-chain settings: the fields are the parameters of the same names (meaning, units,
    default and range: :mod:`pos_plant_sim.parameters`), and the stacks' ``hysteresis`` and
    ``creep``."""

    u_limit_v: float
    amplifier_gain: float
    amplifier_bandwidth_hz: float
    amplifier_slew_rate_v_per_s: float
    bias_voltage_v: float
    stack_voltage_max_v: float
    drive_delay_s: float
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


def amplifier_steps(config: DriveConfig, sample_period_s: float) -> Tuple[float, float]:
    """(the swing's first-order lag factor per step, its largest change per step [V])."""
    bandwidth = config.amplifier_bandwidth_hz
    lowpass = (1.0 - math.exp(-2 * math.pi * bandwidth * sample_period_s)
               if bandwidth > 0 else 1.0)
    max_swing_step = (config.amplifier_slew_rate_v_per_s * sample_period_s
                      if config.amplifier_slew_rate_v_per_s > 0 else math.inf)
    return lowpass, max_swing_step
