"""Differential laser displacement sensors: two per axis, at ±L/2 from the pivot.

Each sensor looks at the plate from a stand-off distance d0; a tilt θ about the axis moves
the point under sensor A (at −L/2) by −(L/2)·sin θ and the point under B (at +L/2) by
+(L/2)·sin θ, so the gaps are::

    d_a = d0 + (L/2) sin θ      d_b = d0 − (L/2) sin θ

and the measured tilt is θ_m = asin((d_a − d_b) / L), independent of d0 and of a common
(piston) motion. Ideal for now: noise, quantisation and delay are the next stage's.
"""

from dataclasses import dataclass
from typing import Tuple

import numpy as np

from pos_plant_sim.errors import StageConfigError

__all__ = ['SensorConfig', 'DifferentialSensors', 'SENSOR_LAYOUT']

SENSOR_LAYOUT = 'x_a,x_b,y_a,y_b'


@dataclass(frozen=True)
class SensorConfig:
    """Sensor geometry.

    Attributes
    ----------
    baseline_m : float > 0
        Distance L between the two sensors of an axis [m].
    standoff_m : float > 0
        Nominal gap d0 between a sensor and the plate [m].
    """

    baseline_m: float = 0.03
    standoff_m: float = 0.002

    def __post_init__(self):
        if not self.baseline_m > 0:
            raise StageConfigError(f'sensor baseline_m = {self.baseline_m!r}: must be > 0 m')
        if not self.standoff_m > 0:
            raise StageConfigError(f'sensor standoff_m = {self.standoff_m!r}: must be > 0 m')


class DifferentialSensors:
    """Both axes' sensor pairs."""

    def __init__(self, config: SensorConfig):
        self.config = config

    def read(self, theta_rad: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Return (readings [m] in SENSOR_LAYOUT order, measured tilt (2,) [rad])."""
        half = 0.5 * self.config.baseline_m * np.sin(theta_rad)
        d0 = self.config.standoff_m
        readings = np.array([d0 + half[0], d0 - half[0], d0 + half[1], d0 - half[1]])
        measured = np.arcsin((readings[[0, 2]] - readings[[1, 3]]) / self.config.baseline_m)
        return readings, measured
