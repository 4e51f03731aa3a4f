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

A path drawn against itself (θy against θx: a circle run for an hour goes round 3,600
times) is decimated in space instead: :class:`Raster` marks the square cells of side 2^e
[rad] that at least one sample fell in, the cells growing (e + 1: four merge into one)
while more than :data:`CELLS` are marked, so every sample's cell is drawn, in memory that
does not grow with the run.
"""

from typing import Optional, Tuple

import numpy as np

__all__ = ['COLUMNS', 'CELLS', 'Envelope', 'Raster']

COLUMNS = 2048
"""At least this many columns once a record is longer (more than a figure's pixel width)."""

CELLS = 16384
"""At most this many marked cells of a :class:`Raster` (a path across a 500-pixel panel
marks a few thousand pixels)."""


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


class Raster:
    """The cells of side 2^exponent [rad] that a path (x, y) passed through (see module
    docstring); ``resolution`` [rad] is the finest cell it starts from, ``cells`` the most
    it marks (default :data:`CELLS`)."""

    def __init__(self, resolution: float = 2.0 ** -30, cells: Optional[int] = None):
        self.exponent = int(np.floor(np.log2(resolution)))
        self._limit = int(CELLS if cells is None else cells)
        self._marked = np.zeros(0, dtype=np.int64)       # keys of the marked cells
        self._new: list = []
        self._new_count = 0

    @property
    def cell(self) -> float:
        """The side of a cell [rad]."""
        return 2.0 ** self.exponent

    def add(self, xy) -> None:
        """Samples (n, 2) [rad]; NaN ones are left out."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        xy = xy[np.all(np.isfinite(xy), axis=1)]
        if not len(xy):
            return
        while True:
            index = np.floor(np.ldexp(xy, -self.exponent))
            if np.max(np.abs(index)) < 2**30:
                break
            self._coarsen()                               # too fine for the keys
        keys = (index[:, 0].astype(np.int64) << 32) + (index[:, 1].astype(np.int64) + 2**31)
        self._new.append(np.unique(keys))
        self._new_count += len(self._new[-1])
        if self._new_count > self._limit:
            self._fold()

    def _fold(self) -> None:
        self._marked = np.unique(np.concatenate([self._marked, *self._new]))
        self._new, self._new_count = [], 0
        while len(self._marked) > self._limit:
            self._coarsen()

    def _coarsen(self) -> None:
        """Cells twice as large: four into one."""
        self._fold_pending()
        x = self._marked >> 32
        y = (self._marked & 0xFFFFFFFF) - 2**31
        self._marked = np.unique(((x >> 1) << 32) + ((y >> 1) + 2**31))
        self.exponent += 1

    def _fold_pending(self) -> None:
        if self._new:
            self._marked = np.unique(np.concatenate([self._marked, *self._new]))
            self._new, self._new_count = [], 0

    def image(self, side: int = 512):
        """(image, extent): the marked cells as a boolean image (rows: y upwards) of at most
        ``side`` cells a side (coarser cells, four into one, until it fits), and its
        [x0, x1, y0, y1] [rad] for matplotlib's ``imshow(origin='lower')``; (None, None)
        if nothing was added."""
        self._fold_pending()
        if not len(self._marked):
            return None, None
        x = self._marked >> 32
        y = (self._marked & 0xFFFFFFFF) - 2**31
        exponent = self.exponent
        while max(int(x.max() - x.min()), int(y.max() - y.min())) >= side:
            x, y, exponent = x >> 1, y >> 1, exponent + 1
        image = np.zeros((int(y.max() - y.min()) + 1, int(x.max() - x.min()) + 1), dtype=bool)
        image[y - y.min(), x - x.min()] = True
        cell = 2.0 ** exponent
        return image, [float(x.min()) * cell, float(x.max() + 1) * cell,
                       float(y.min()) * cell, float(y.max() + 1) * cell]

    def cells(self):
        """(x, y) [rad] of the lower-left corners of the marked cells, and their side."""
        self._fold_pending()
        x = (self._marked >> 32).astype(np.float64)
        y = ((self._marked & 0xFFFFFFFF) - 2**31).astype(np.float64)
        return np.ldexp(x, self.exponent), np.ldexp(y, self.exponent), self.cell
