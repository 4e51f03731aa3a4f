"""Differential laser displacement sensors: two per axis, at ±L/2 from the pivot.

Each sensor looks at the plate from a stand-off distance d0; a tilt θ about the axis moves
the point under sensor A (at −L/2) by −(L/2)·sin θ and the point under B (at +L/2) by
+(L/2)·sin θ, so the gaps are::

    d_a = d0 + (L/2) sin θ + n_a      d_b = d0 − (L/2) sin θ + n_b

with n white Gaussian reading noise (rms σ, seeded), each reading then quantised to the
sensor's resolution q (round to the nearest multiple), and the measured tilt is
θ_m = asin((d_a − d_b) / L): independent of d0 and of a common (piston) motion. The tilt
noise this gives is √2 σ / L rms (plus √2 q / (√12 L) from quantisation when q ≫ 0).
An optional delay of whole samples returns the readings of step k − delay at step k (the
first ``delay`` steps see the plate at rest). Computed by
:func:`pos_plant_sim.kernels.plant_observe` (sin and asin: glibc's).
"""

import math
from dataclasses import dataclass

from pos_common.param_spec import parameter_fields
from pos_plant_sim.errors import StageConfigError
from pos_plant_sim.parameters import PARAMETERS

__all__ = ['SensorConfig', 'SENSOR_LAYOUT']

SENSOR_LAYOUT = 'x_a,x_b,y_a,y_b'


@dataclass(frozen=True)
@parameter_fields(PARAMETERS, prefix='sensor_', error=StageConfigError)
class SensorConfig:
    """Sensor geometry and imperfections: the parameters ``sensor_*`` (meaning, units,
    default and range: :mod:`pos_plant_sim.parameters`)."""

    baseline_m: float
    standoff_m: float
    noise_rms_m: float
    quantization_m: float
    delay_steps: int

    @property
    def tilt_noise_rms_rad(self) -> float:
        """Rms noise of the measured tilt from reading noise and quantisation [rad]."""
        per_reading = self.noise_rms_m**2 + self.quantization_m**2 / 12.0
        return math.sqrt(2.0 * per_reading) / self.baseline_m
