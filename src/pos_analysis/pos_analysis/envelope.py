"""Long signals decimated for a plot by a rule a reader can see: min/max envelopes.

A plot of an hour at 10 kHz (36 million samples per line) on 800 pixel columns cannot show
every sample, and taking every Nth hides the peaks between them. :class:`Envelope` keeps,
for each column of 2^k consecutive steps, the smallest and the largest value of every
channel; the plot fills between them (every sample lies inside), and its caption names
2^k. The number of columns stays between :data:`COLUMNS` and 2 × :data:`COLUMNS`
whatever the run's length: when the steps outgrow them, neighbouring columns merge in
pairs (min of the mins, max of the maxes), so the envelope is exact for any length, in
memory that does not grow with it. A record of up to 2 × :data:`COLUMNS` steps keeps every
sample (2^0 steps per column).
"""

from typing import Tuple

import numpy as np

__all__ = ['COLUMNS', 'Envelope']

COLUMNS = 2048
"""At least this many columns once a record is longer (more than a figure's pixel width)."""


class Envelope:
    """Min and max per column of 2^k steps of ``channels`` values (see module docstring).

    Steps are non-negative integers; they may come in any order and with gaps (a column
    no step fell into is NaN and not drawn).
    """

    def __init__(self, channels: int, columns: int = COLUMNS):
        self.channels = int(channels)
        self._limit = 2 * int(columns)
        self.shift = 0                     # a column holds 2^shift steps
        self._low = np.full((self._limit, self.channels), np.inf)
        self._high = np.full((self._limit, self.channels), -np.inf)
        self._last = -1                    # the last column any step fell into

    @property
    def steps_per_column(self) -> int:
        return 1 << self.shift

    def add(self, steps, values) -> None:
        """``values`` (n, channels) at ``steps`` (n,) int. NaN values are left out."""
        steps = np.asarray(steps, dtype=np.int64)
        if not len(steps):
            return
        values = np.asarray(values, dtype=np.float64).reshape(len(steps), self.channels)
        if int(steps.min()) < 0:
            raise ValueError(f'envelope: step {int(steps.min())}: steps must be >= 0')
        while (int(steps.max()) >> self.shift) >= self._limit:
            self._merge()
        column = steps >> self.shift
        np.fmin.at(self._low, column, values)
        np.fmax.at(self._high, column, values)
        self._last = max(self._last, int(column.max()))

    def _merge(self) -> None:
        """Neighbouring columns in pairs: twice the steps per column."""
        half = self._limit // 2
        for array, pick in ((self._low, np.fmin), (self._high, np.fmax)):
            merged = pick(array[0::2], array[1::2])
            array[:half] = merged
            array[half:] = np.inf if pick is np.fmin else -np.inf
        self._last //= 2
        self.shift += 1

    def columns(self, sample_period_s: float) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t, low, high): each column's first step's time [s] (sample k at k·Ts), and the
        min and max of each channel there ((columns, channels); NaN where no step fell)."""
        count = self._last + 1
        low, high = self._low[:count].copy(), self._high[:count].copy()
        empty = ~np.isfinite(low) & ~np.isfinite(high) & (low > high)
        low[empty] = high[empty] = np.nan
        t = (np.arange(count, dtype=np.int64) << self.shift) * sample_period_s
        return t, low, high
