"""The hysteresis ratio of a stage, as the suite defines it (ROS-free).

The suite's convention (docs/architecture.md): the largest gap between the ascending and
descending branches of a quasi-static input cycle, divided by the output's peak-to-peak, for
a stated input amplitude. :func:`loop_ratio` is that one definition: the plant calibrates
its hysteresis models with it, the metrics measure recordings with it, and the tests check
both against it.
"""

from typing import Tuple

import numpy as np

__all__ = ['loop_ratio']


def loop_ratio(x: np.ndarray, y: np.ndarray) -> Tuple[float, float]:
    """Hysteresis of the loop y(x) traced by one cycle: (largest branch gap, ratio).

    The samples are split into ascending (dx > 0) and descending (dx < 0) runs; both
    branches are interpolated onto a common grid of x inside the overlap of their ranges,
    and the gap is the largest |y_desc − y_asc| there. Ratio = gap / (max y − min y).
    Units of the gap are y's.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    dx = np.diff(x)
    up = dx > 0
    down = dx < 0
    if not up.any() or not down.any():
        raise ValueError('loop_ratio needs a cycle with both ascending and descending input')
    xa, ya = x[1:][up], y[1:][up]
    xd, yd = x[1:][down], y[1:][down]
    low = max(xa.min(), xd.min())
    high = min(xa.max(), xd.max())
    grid = np.linspace(low, high, 2001)
    order_a = np.argsort(xa, kind='stable')
    order_d = np.argsort(xd, kind='stable')
    gap = np.max(np.abs(np.interp(grid, xd[order_d], yd[order_d])
                        - np.interp(grid, xa[order_a], ya[order_a])))
    span = float(np.max(y) - np.min(y))
    return float(gap), float(gap / span) if span > 0 else 0.0
