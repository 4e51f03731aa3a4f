"""Deadline statistics of a paced run, from its per-step lateness and missed flags.

Lateness [ns] of step k: the time its I/O began minus its deadline t0 + k·Ts; missed: its
drive was written after its period ended (t0 + (k+1)·Ts). The summary gives the lateness's
p50 / p99 / p99.9 / max in µs (numpy's linear interpolation between order statistics), the
missed steps and the longest run of consecutive missed steps (what a watchdog's
``max_missed_in_row`` is compared with).
"""

import re
from dataclasses import asdict, dataclass
from typing import Dict, Optional, Tuple

import numpy as np

__all__ = ['DeadlineStats', 'deadline_stats', 'longest_run', 'PACED_RUN_EVENT',
           'paced_run_text', 'paced_run_times']

PACED_RUN_EVENT = 'paced_run_done'
"""The event code of a real-time run's end (the loop node's): its text carries the paced
wall time (:func:`paced_run_text`), which the summary reads back (:func:`paced_run_times`)."""
_PACED_TEXT = re.compile(r'in (?P<wall>[0-9.eE+-]+) s of wall time .* came '
                         r'(?P<delay>[0-9.eE+-]+) s after the start signal')


@dataclass(frozen=True)
class DeadlineStats:
    """Deadline statistics of ``steps`` steps (lateness in µs)."""

    steps: int
    p50_late_us: float
    p99_late_us: float
    p999_late_us: float
    max_late_us: float
    missed: int
    longest_missed_run: int

    @property
    def missed_ppm(self) -> float:
        """Missed steps per million steps."""
        return 1e6 * self.missed / self.steps if self.steps else 0.0

    def as_dict(self) -> Dict[str, float]:
        return asdict(self)


def longest_run(flags) -> int:
    """The longest run of consecutive true values in ``flags`` (0 if none)."""
    flags = np.asarray(flags, dtype=bool)
    if not flags.any():
        return 0
    # Edges of the runs: +1 where one starts, −1 one past where it ends.
    edges = np.diff(np.concatenate([[0], flags.astype(np.int8), [0]]))
    return int((np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)).max())


def deadline_stats(lateness_ns, missed) -> DeadlineStats:
    """Statistics of a run's per-step ``lateness_ns`` and ``missed`` (equal lengths).

    Raises
    ------
    ValueError
        The two arrays differ in length.
    """
    lateness = np.asarray(lateness_ns, dtype=np.int64)
    missed = np.asarray(missed, dtype=bool)
    if lateness.shape != missed.shape or lateness.ndim != 1:
        raise ValueError(f'lateness {lateness.shape} and missed {missed.shape}: must be '
                         'one-dimensional arrays of equal length')
    if len(lateness) == 0:
        return DeadlineStats(0, 0.0, 0.0, 0.0, 0.0, 0, 0)
    p50, p99, p999 = np.percentile(lateness, [50.0, 99.0, 99.9]) / 1e3
    return DeadlineStats(len(lateness), float(p50), float(p99), float(p999),
                         float(lateness.max()) / 1e3, int(missed.sum()), longest_run(missed))


def paced_run_text(steps: int, wall_s: float, start_delay_s: float, pace: str) -> str:
    """The text of the :data:`PACED_RUN_EVENT` event: ``steps`` steps at ``pace`` in
    ``wall_s`` [s] from step 0's deadline to the end of the last step, which deadline came
    ``start_delay_s`` [s] after the start signal (the loop waits for its first reference)."""
    return (f"{steps} steps at pace {pace} in {wall_s:.6f} s of wall time (step 0's deadline "
            f"to the end of the last step); step 0's deadline came {start_delay_s:.6f} s "
            'after the start signal')


def paced_run_times(text: str) -> Optional[Tuple[float, float]]:
    """(wall_s, start_delay_s) from a :func:`paced_run_text` text, or None."""
    match = _PACED_TEXT.search(text)
    if match is None:
        return None
    return float(match['wall']), float(match['delay'])
