"""Pointing metrics computed from recorded signals (ROS-free, SI in, µrad out where named).

Reported tracking error = true tilt − reference at the same step (ARCHITECTURE.md).
"""

from dataclasses import dataclass
from typing import Dict, Tuple

import numpy as np

from pos_common.units import URAD

__all__ = ['AxisErrorStats', 'tracking_error_stats', 'align_by_step']


@dataclass(frozen=True)
class AxisErrorStats:
    """Error statistics of one axis over a window [µrad]."""

    max_abs_urad: float
    rms_urad: float
    samples: int


def align_by_step(steps_a: np.ndarray, steps_b: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Indices (ia, ib) with steps_a[ia] == steps_b[ib], in step order."""
    _, ia, ib = np.intersect1d(steps_a, steps_b, assume_unique=True, return_indices=True)
    return ia, ib


def tracking_error_stats(steps: np.ndarray, truth_rad: np.ndarray, reference_rad: np.ndarray,
                         sample_period_s: float, window_s: Tuple[float, float]
                         ) -> Dict[str, AxisErrorStats]:
    """Max |e| and RMS e per axis of e = truth − reference over ``window_s``.

    Parameters
    ----------
    steps : (N,) int
        Step index of each sample.
    truth_rad, reference_rad : (N, 2) float
        True tilt and reference at those steps [rad].
    sample_period_s : float
        Ts [s]; sample k is at t = k Ts.
    window_s : (start, end)
        Inclusive window in simulated time [s].
    """
    time_s = np.asarray(steps) * sample_period_s
    inside = (time_s >= window_s[0] - 1e-12) & (time_s <= window_s[1] + 1e-12)
    error = (np.asarray(truth_rad) - np.asarray(reference_rad))[inside]
    result = {}
    for index, axis in enumerate('xy'):
        e = error[:, index]
        if e.size == 0:
            result[axis] = AxisErrorStats(float('nan'), float('nan'), 0)
        else:
            result[axis] = AxisErrorStats(float(np.max(np.abs(e)) / URAD),
                                          float(np.sqrt(np.mean(e**2)) / URAD), int(e.size))
    return result
