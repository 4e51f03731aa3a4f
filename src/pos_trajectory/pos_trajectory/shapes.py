"""Reference shapes, as functions of simulated time (SI: rad, s).

- circle, Eq. 38:            θx = R sin(2π f t),  θy = R cos(2π f t)
- inclined ellipse, Eq. 39:  θx = R sin(2π f t),  θy = R cos(2π f t + φ), φ = π/5 in the paper
- hold:                      θx = θx0,  θy = θy0

The paper's circle starts at θy = R (a 600 µrad jump at t = 0); the default report window
skips the first second for that reason. A shape whose peak leaves the stage's range
(about ±1.2 mrad) is refused when it is built.
"""

import math
from dataclasses import dataclass
from typing import Tuple

import numpy as np

from pos_common.units import URAD
from pos_trajectory.errors import TrajectoryConfigError

__all__ = ['Shape', 'Ellipse', 'Hold', 'make_shape', 'SHAPES', 'STAGE_RANGE_RAD']

STAGE_RANGE_RAD = 1.2e-3
"""Tilt range of the stage per axis [rad] (measured ±1.21 / ±1.19 mrad)."""

SHAPES = ('circle', 'ellipse', 'hold')


class Shape:
    """A reference trajectory θ(t) = (θx(t), θy(t)) [rad]."""

    def sample(self, time_s: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def peak_rad(self) -> Tuple[float, float]:
        """Largest |θx|, |θy| over all time [rad]."""
        raise NotImplementedError

    def check_range(self, limit_rad: float = STAGE_RANGE_RAD) -> None:
        for axis, peak in zip('xy', self.peak_rad(), strict=True):
            if peak > limit_rad:
                raise TrajectoryConfigError(
                    f'trajectory peak on {axis} = {peak / URAD:.1f} urad: beyond the stage '
                    f'range of +/-{limit_rad / URAD:.0f} urad')


@dataclass(frozen=True)
class Ellipse(Shape):
    """θx = Ax sin(2π f t), θy = Ay cos(2π f t + φ); the circle of Eq. 38 has φ = 0.

    Attributes
    ----------
    amplitude_x_rad, amplitude_y_rad : float >= 0
    frequency_hz : float > 0
    phase_y_rad : float
    """

    amplitude_x_rad: float
    amplitude_y_rad: float
    frequency_hz: float
    phase_y_rad: float = 0.0

    def __post_init__(self):
        if not self.frequency_hz > 0:
            raise TrajectoryConfigError(
                f'frequency_hz = {self.frequency_hz!r}: must be > 0 Hz')
        if self.amplitude_x_rad < 0 or self.amplitude_y_rad < 0:
            raise TrajectoryConfigError('amplitudes must be >= 0')

    def sample(self, time_s):
        phase = 2 * math.pi * self.frequency_hz * np.asarray(time_s, dtype=float)
        return (self.amplitude_x_rad * np.sin(phase),
                self.amplitude_y_rad * np.cos(phase + self.phase_y_rad))

    def peak_rad(self):
        return self.amplitude_x_rad, self.amplitude_y_rad


@dataclass(frozen=True)
class Hold(Shape):
    """A constant tilt (θx0, θy0) [rad]."""

    x_rad: float
    y_rad: float

    def sample(self, time_s):
        time_s = np.asarray(time_s, dtype=float)
        return np.full(time_s.shape, self.x_rad), np.full(time_s.shape, self.y_rad)

    def peak_rad(self):
        return abs(self.x_rad), abs(self.y_rad)


def make_shape(name: str, *, amplitude_rad: float, frequency_hz: float,
               phase_y_rad: float = math.pi / 5, hold_x_rad: float = 0.0,
               hold_y_rad: float = 0.0) -> Shape:
    """Build a shape by name and check it against the stage range.

    ``amplitude_rad`` and ``frequency_hz`` are the circle's and ellipse's R and f;
    ``phase_y_rad`` the ellipse's φ; ``hold_*`` the constant of ``hold``.
    """
    if name == 'circle':
        shape = Ellipse(amplitude_rad, amplitude_rad, frequency_hz, 0.0)
    elif name == 'ellipse':
        shape = Ellipse(amplitude_rad, amplitude_rad, frequency_hz, phase_y_rad)
    elif name == 'hold':
        shape = Hold(hold_x_rad, hold_y_rad)
    else:
        raise TrajectoryConfigError(
            f"shape = {name!r}: allowed {', '.join(repr(s) for s in SHAPES)}")
    shape.check_range()
    return shape
