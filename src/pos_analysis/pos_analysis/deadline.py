"""Deadline statistics of a paced run, from its per-step lateness and missed flags.

Lateness [ns] of step k: the time its I/O began minus its deadline t0 + k·Ts; I/O latency
[ns]: from its I/O begun (the sensors read) to its drive written; missed: its drive was
written after its period ended (t0 + (k+1)·Ts), so missed ⇔ lateness + I/O latency > Ts. The
summary gives the lateness's p50 / p99 / p99.9 / max in µs (numpy's linear interpolation
between order statistics), the I/O latency's p50 / p99.9 / max (recordings made before it
have none), the missed steps and the longest run of consecutive missed steps (what a
watchdog's ``max_missed_in_row`` is compared with).

:class:`DeadlineAccumulator` computes the same numbers block by block, in memory that does
not grow with the run's length: each of the two latencies goes to an unnamed temporary file
(8 bytes a step, on disk), from which the order statistics the percentiles interpolate between are
found exactly, by counting in narrowing ranges of values (a few reads of the file), not by
a sketch; so the numbers equal ``np.percentile``'s over the whole array, to the last bit.
"""

import re
import tempfile
from dataclasses import asdict, dataclass
from typing import Callable, Dict, Iterator, List, Optional, Tuple

import numpy as np

__all__ = ['DeadlineStats', 'deadline_stats', 'DeadlineAccumulator', 'PERCENTILES', 'longest_run',
           'deadline_columns',
           'PACED_RUN_EVENT', 'paced_run_text', 'paced_run_times']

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
    p50_io_us: Optional[float] = None
    p999_io_us: Optional[float] = None
    max_io_us: Optional[float] = None
    """The I/O latency's (None: not recorded)."""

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


PERCENTILES = (50.0, 99.0, 99.9)
"""The lateness percentiles of the summary [%]."""


def _percentiles(count: int, order_statistic: Callable[[List[int]], Dict[int, int]]
                 ) -> np.ndarray:
    """:data:`PERCENTILES` of ``count`` integers by numpy's linear method (its
    ``_quantile`` and ``_lerp``, step for step, so the same floats come out), given
    ``order_statistic(ranks)`` -> {rank: the rank-th smallest value (0-based)}."""
    quantiles = np.true_divide(np.asarray(PERCENTILES), 100)
    virtual = (count - 1) * quantiles
    previous = np.floor(virtual)
    following = previous + 1
    above = virtual >= count - 1
    previous[above] = following[above] = count - 1
    previous, following = previous.astype(np.intp), following.astype(np.intp)
    gamma = np.where(above, 0.0, virtual - previous)
    values = order_statistic(sorted(set(previous.tolist()) | set(following.tolist())))
    a = np.asarray([values[int(i)] for i in previous], dtype=np.int64)
    b = np.asarray([values[int(i)] for i in following], dtype=np.int64)
    difference = b - a
    result = np.add(a, difference * gamma)
    np.subtract(b, difference * (1 - gamma), out=result, where=gamma >= 0.5,
                casting='unsafe')
    return result


def _checked(lateness_ns, missed, io_latency_ns=None):
    """(lateness int64, missed bool, I/O latency int64 or None) as one-dimensional arrays
    of equal length.

    Raises
    ------
    ValueError
        They are not.
    """
    lateness = np.asarray(lateness_ns, dtype=np.int64)
    missed = np.asarray(missed, dtype=bool)
    io = None if io_latency_ns is None else np.asarray(io_latency_ns, dtype=np.int64)
    if (lateness.shape != missed.shape or lateness.ndim != 1
            or (io is not None and io.shape != lateness.shape)):
        raise ValueError(f'lateness {lateness.shape}, missed {missed.shape} and I/O latency '
                         f'{None if io is None else io.shape}: must be one-dimensional '
                         'arrays of equal length')
    return lateness, missed, io


class _OnDisk:
    """Integers added block by block to an unnamed temporary file, and their order
    statistics found exactly (see module docstring)."""

    _CHUNK = 1 << 16          # values read from the file at a time
    _COLLECT = 1 << 16        # values few enough to sort in memory
    _BINS = 4096

    def __init__(self):
        self._file = tempfile.TemporaryFile(prefix='pos-latency-')
        self.count = 0
        self.min: Optional[int] = None
        self.max: Optional[int] = None

    def close(self) -> None:
        self._file.close()

    def add(self, values: np.ndarray) -> None:
        values.tofile(self._file)
        self.count += len(values)
        low, high = int(values.min()), int(values.max())
        self.min = low if self.min is None else min(self.min, low)
        self.max = high if self.max is None else max(self.max, high)

    def _chunks(self) -> Iterator[np.ndarray]:
        self._file.flush()
        self._file.seek(0)
        while True:
            chunk = np.fromfile(self._file, dtype=np.int64, count=self._CHUNK)
            if not len(chunk):
                return
            yield chunk

    def order_statistic(self, rank: int) -> int:
        """The ``rank``-th smallest value (0-based), exactly: count the values in ``_BINS``
        bins over a range known to hold it, narrow to its bin, and once few enough values
        lie in the range, sort them."""
        low, high = self.min, self.max
        while True:
            if low == high:
                return low
            inside = below = 0
            counts = np.zeros(self._BINS, dtype=np.int64)
            width = max(1, -(-(high - low + 1) // self._BINS))
            for chunk in self._chunks():
                below += int(np.count_nonzero(chunk < low))
                within = chunk[(chunk >= low) & (chunk <= high)]
                inside += len(within)
                counts += np.bincount((within - low) // width, minlength=self._BINS)
            if inside <= self._COLLECT:
                values = np.concatenate([chunk[(chunk >= low) & (chunk <= high)]
                                         for chunk in self._chunks()])
                return int(np.partition(values, rank - below)[rank - below])
            cumulative = below + np.cumsum(counts)
            b = int(np.searchsorted(cumulative, rank, side='right'))
            low, high = low + b * width, min(high, low + (b + 1) * width - 1)

    def percentiles_us(self) -> np.ndarray:
        """:data:`PERCENTILES` of the values [ns], in µs."""
        return _percentiles(self.count, lambda ranks: {
            rank: self.order_statistic(rank) for rank in ranks}) / 1e3


class DeadlineAccumulator:
    """:class:`DeadlineStats` of a run's steps added block by block (see module docstring).

    Use as a context manager, or call :meth:`close`, to remove the temporary files.
    """

    def __init__(self):
        self._lateness = _OnDisk()
        self._io: Optional[_OnDisk] = _OnDisk()   # None once a block came without it
        self.steps = 0
        self.missed = 0
        self.longest = 0
        self._run = 0           # missed steps in a row at the end of what was added

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def close(self) -> None:
        self._lateness.close()
        if self._io is not None:
            self._io.close()

    def add(self, lateness_ns, missed, io_latency_ns=None) -> None:
        """The next steps' lateness [ns], missed flags and I/O latency [ns] (equal lengths;
        None: not recorded, and then the result has none).

        Raises
        ------
        ValueError
            The arrays differ in length.
        """
        lateness, missed, io = _checked(lateness_ns, missed, io_latency_ns)
        if not len(lateness):
            return
        self._lateness.add(lateness)
        if io is None and self._io is not None:
            self._io.close()
            self._io = None
        elif self._io is not None:
            self._io.add(io)
        self.steps += len(lateness)
        self.missed += int(missed.sum())
        # The longest run: the one carried over from the blocks before joins this one's first.
        if missed.all():
            self.longest = max(self.longest, self._run + len(missed))
            self._run += len(missed)
            return
        first = int(np.argmin(missed))                    # the first step not missed
        last = len(missed) - 1 - int(np.argmin(missed[::-1]))
        self.longest = max(self.longest, self._run + first, longest_run(missed))
        self._run = len(missed) - 1 - last

    def result(self) -> DeadlineStats:
        """The statistics of every step added."""
        if not self.steps:
            return DeadlineStats(0, 0.0, 0.0, 0.0, 0.0, 0, 0)
        p50, p99, p999 = self._lateness.percentiles_us()
        io = ({} if self._io is None
              else _io_fields(self._io.percentiles_us(), self._io.max))
        return DeadlineStats(self.steps, float(p50), float(p99), float(p999),
                             float(self._lateness.max) / 1e3, self.missed, self.longest, **io)


def _io_fields(percentiles_us: np.ndarray, max_ns: int) -> Dict[str, float]:
    """DeadlineStats' I/O latency fields from its :data:`PERCENTILES` [µs] and max [ns]."""
    p50, _, p999 = percentiles_us
    return dict(p50_io_us=float(p50), p999_io_us=float(p999), max_io_us=float(max_ns) / 1e3)


def _in_memory_percentiles_us(values: np.ndarray) -> np.ndarray:
    return _percentiles(len(values), lambda ranks: dict(zip(
        ranks, np.partition(values, ranks)[ranks].tolist(), strict=True))) / 1e3


def deadline_stats(lateness_ns, missed, io_latency_ns=None) -> DeadlineStats:
    """Statistics of a run's per-step ``lateness_ns``, ``missed`` and ``io_latency_ns``
    (equal lengths; None: not recorded), all in memory (:class:`DeadlineAccumulator` gives
    the same numbers block by block).

    Raises
    ------
    ValueError
        The arrays differ in length.
    """
    lateness, missed, io = _checked(lateness_ns, missed, io_latency_ns)
    if len(lateness) == 0:
        return DeadlineStats(0, 0.0, 0.0, 0.0, 0.0, 0, 0)
    p50, p99, p999 = _in_memory_percentiles_us(lateness)
    extra = {} if io is None else _io_fields(_in_memory_percentiles_us(io), int(io.max()))
    return DeadlineStats(len(lateness), float(p50), float(p99), float(p999),
                         float(lateness.max()) / 1e3, int(missed.sum()), longest_run(missed),
                         **extra)


def deadline_columns(block) -> Tuple[np.ndarray, np.ndarray, Optional[np.ndarray]]:
    """(lateness [ns], missed, I/O latency [ns] or None if not recorded) of a ``deadline``
    table's block, as :func:`deadline_stats` and :meth:`DeadlineAccumulator.add` take them."""
    io = (block['io_latency_ns'][:, 0].astype(np.int64) if 'io_latency_ns' in block.columns
          else None)
    return block['lateness_ns'][:, 0].astype(np.int64), block['missed'][:, 0] != 0, io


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
