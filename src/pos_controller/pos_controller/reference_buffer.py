"""Future setpoints received in chunks, looked up by step index (ROS-free)."""

from typing import Dict, Optional, Tuple

import numpy as np

__all__ = ['ReferenceBuffer', 'MAX_REFERENCE_RAD', 'chunk_problem']

MAX_REFERENCE_RAD = 0.01
"""Largest |setpoint| a reference chunk may hold [rad]: ten times the stage's range."""


def chunk_problem(x_rad: np.ndarray, y_rad: np.ndarray) -> Optional[str]:
    """What is wrong with a reference chunk's setpoints [rad] (None: nothing), as a
    rejection names it."""
    if len(x_rad) != len(y_rad):
        return f'x has {len(x_rad)} samples, y {len(y_rad)}'
    if not (np.all(np.isfinite(x_rad)) and np.all(np.isfinite(y_rad))):
        return 'a value is not finite'
    if len(x_rad) and max(np.max(np.abs(x_rad)), np.max(np.abs(y_rad))) > MAX_REFERENCE_RAD:
        return f'a value is beyond {MAX_REFERENCE_RAD:g} rad'
    return None


class ReferenceBuffer:
    """Holds reference chunks and answers r(k); forgets steps before the last lookup.

    A step that is not (yet) covered gives ``None``: the controller then waits, it never
    reuses a stale setpoint.
    """

    def __init__(self):
        self._chunks: Dict[int, Tuple[np.ndarray, np.ndarray]] = {}
        self._starts = []

    def add(self, start_step: int, x_rad, y_rad) -> None:
        """Store a chunk of setpoints for steps start_step, start_step + 1, ... [rad]."""
        if len(x_rad) != len(y_rad):
            raise ValueError(f'reference chunk at step {start_step}: x has {len(x_rad)} '
                             f'samples, y has {len(y_rad)}')
        self._chunks[int(start_step)] = (np.asarray(x_rad, dtype=float),
                                         np.asarray(y_rad, dtype=float))
        self._starts = sorted(self._chunks)

    def get(self, step: int) -> Optional[Tuple[float, float]]:
        """(r_x, r_y) [rad] for ``step``, or None if not received."""
        for start in self._starts:
            x, y = self._chunks[start]
            if start <= step < start + len(x):
                self._drop_before(start)
                return float(x[step - start]), float(y[step - start])
        return None

    def _drop_before(self, start: int) -> None:
        old = [s for s in self._starts if s < start]
        for s in old:
            del self._chunks[s]
        if old:
            self._starts = sorted(self._chunks)
