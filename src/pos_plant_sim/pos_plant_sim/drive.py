"""The drive chain: control signal → ×10 amplifier → push-pull PZT stacks.

For each axis, the control signal u [V] is saturated to [−u_limit, +u_limit], amplified by
the high-voltage amplifier (gain G_amp, 10 in the paper) and applied push-pull to the two
stacks of that axis (FM-1/FM-2 tilt about x, FM-3/FM-4 about y)::

    V_plus  = V_bias + G_amp · u        V_minus = V_bias − G_amp · u

each limited to [0, V_max]. The stage's dynamics (Eq. 27) are identified from u, so the
effective input that drives them is the differential stack voltage mapped back to u::

    u_eff = (V_plus − V_minus) / (2 G_amp)

which equals the saturated u while no stack limit is hit. Hysteresis of the stacks is the
seam for the next stage of the simulator: ``hysteresis='none'`` is the only model so far.
"""

from dataclasses import dataclass

import numpy as np

from pos_plant_sim.errors import StageConfigError

__all__ = ['DriveConfig', 'DriveChain', 'HYSTERESIS_MODELS']

HYSTERESIS_MODELS = ('none',)


@dataclass(frozen=True)
class DriveConfig:
    """Drive-chain settings.

    Attributes
    ----------
    u_limit_v : float > 0
        Saturation of the control signal per axis [V] (the suite's range is ±5 V).
    amplifier_gain : float > 0
        High-voltage amplifier gain [V/V].
    bias_voltage_v : float
        Stack bias voltage V_bias [V].
    stack_voltage_max_v : float > 0
        Upper limit of each stack's voltage [V]; the lower limit is 0 V.
    hysteresis : str
        Stack hysteresis model, one of ``HYSTERESIS_MODELS``.
    """

    u_limit_v: float = 5.0
    amplifier_gain: float = 10.0
    bias_voltage_v: float = 60.0
    stack_voltage_max_v: float = 120.0
    hysteresis: str = 'none'

    def __post_init__(self):
        if not self.u_limit_v > 0:
            raise StageConfigError(f'u_limit_v = {self.u_limit_v!r}: must be > 0 V')
        if not self.amplifier_gain > 0:
            raise StageConfigError(
                f'amplifier_gain = {self.amplifier_gain!r}: must be > 0')
        if not self.stack_voltage_max_v > 0:
            raise StageConfigError(
                f'stack_voltage_max_v = {self.stack_voltage_max_v!r}: must be > 0 V')
        if not 0 <= self.bias_voltage_v <= self.stack_voltage_max_v:
            raise StageConfigError(
                f'bias_voltage_v = {self.bias_voltage_v!r}: must be in '
                f'[0, stack_voltage_max_v = {self.stack_voltage_max_v:g}] V')
        if self.hysteresis not in HYSTERESIS_MODELS:
            raise StageConfigError(f'hysteresis = {self.hysteresis!r}: allowed '
                                   + ', '.join(repr(m) for m in HYSTERESIS_MODELS))


class DriveChain:
    """Maps the control signal to stack voltages and to the effective plant input."""

    def __init__(self, config: DriveConfig):
        self.config = config
        self.stack_voltage_v = np.full(4, config.bias_voltage_v)

    def reset(self) -> None:
        self.stack_voltage_v[:] = self.config.bias_voltage_v

    @property
    def hysteresis_state(self) -> np.ndarray:
        """Flattened hysteresis state (empty without hysteresis)."""
        return np.zeros(0)

    @property
    def hysteresis_layout(self) -> str:
        return ''

    def saturate(self, u_v: np.ndarray) -> np.ndarray:
        """Control signal clipped to ±u_limit_v [V]."""
        limit = self.config.u_limit_v
        return np.clip(u_v, -limit, limit)

    def apply(self, u_v: np.ndarray) -> np.ndarray:
        """Drive the stacks with control signal ``u_v`` (2,) [V]; return u_eff (2,) [V]."""
        c = self.config
        u = self.saturate(np.asarray(u_v, dtype=float))
        swing = c.amplifier_gain * u
        # FM-1, FM-2 (axis x), FM-3, FM-4 (axis y): push-pull about the bias.
        volts = c.bias_voltage_v + np.array([swing[0], -swing[0], swing[1], -swing[1]])
        np.clip(volts, 0.0, c.stack_voltage_max_v, out=volts)
        self.stack_voltage_v[:] = volts
        return np.array([volts[0] - volts[1], volts[2] - volts[3]]) / (2 * c.amplifier_gain)
