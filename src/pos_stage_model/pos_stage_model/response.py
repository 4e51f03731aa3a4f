"""Frequency responses of the stage model (ROS-free).

The discrete response is that of the exact ZOH of a path, in Eq. 28's form
(b1 z⁻¹ + b2 z⁻²) / (1 + a1 z⁻¹ + a2 z⁻²), evaluated on the unit circle z = exp(j 2π f Ts):
the sampled plant as a discrete controller sees it, one-sample delay included.
"""

from typing import Dict

import numpy as np

from pos_stage_model.model import EQ27_PATHS_URAD, SecondOrderPath, path_zoh_coefficients
from pos_stage_model.units import URAD

__all__ = ['path_response', 'eq27_discrete_response']


def path_response(path: SecondOrderPath, frequency_hz, sample_period_s: float) -> np.ndarray:
    """Exact-ZOH response of ``path`` at ``frequency_hz`` [Hz] (complex, ``path``'s units)."""
    num, den = path_zoh_coefficients(path, sample_period_s)
    z_inv = np.exp(-2j * np.pi * np.asarray(frequency_hz) * sample_period_s)
    return (num[0] * z_inv + num[1] * z_inv**2) / (1 + den[1] * z_inv + den[2] * z_inv**2)


def eq27_discrete_response(path: str, frequency_hz, sample_period_s: float,
                           paths: Dict[str, SecondOrderPath] = EQ27_PATHS_URAD) -> np.ndarray:
    """Eq. 27's path ``'xx'``, ``'xy'``, ``'yx'`` or ``'yy'``, ZOH-sampled at Ts, at
    ``frequency_hz`` [rad/V] (complex)."""
    return path_response(paths[path], frequency_hz, sample_period_s) * URAD
