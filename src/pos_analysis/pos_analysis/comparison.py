"""Two recordings of one configuration compared, step by step (ROS-free): ``rerun``'s verdict.

On one kind of machine with the pinned wheels a run repeats bit for bit. On another CPU
the numbers may part in the last bits (:mod:`pos_common.machine`), and an adaptive loop
carries the difference on; so the verdict says where they part and whether the machines
allow a bit-for-bit claim at all, instead of claiming either without checking.
"""

from typing import Dict, Iterator, List, NamedTuple, Optional, Tuple

import numpy as np

from pos_analysis.signals import BLOCK_ROWS
from pos_analysis.summary import SIGNAL_ROWS, signal_rows
from pos_common.machine import fingerprint_differences

__all__ = ['Divergence', 'first_divergence', 'compare_recordings', 'rerun_verdict']


class Divergence(NamedTuple):
    """Where two recordings' per-step signals first differ (step None: nowhere)."""

    step: Optional[int]
    signal: str
    steps_compared: int


def first_divergence(old: Dict[str, np.ndarray], new: Dict[str, np.ndarray]) -> Divergence:
    """The first step at which any signal of ``new`` differs from ``old`` in any bit (rows
    as :func:`~pos_analysis.summary.load_signals` gives them: the step, then the fields; a
    NaN equals a NaN). A signal that one recording has for more steps than the other
    differs at the first step the shorter lacks."""
    first, where, compared = None, '', 0
    for name in sorted(set(old) | set(new)):
        a, b = old.get(name, np.zeros((0, 1))), new.get(name, np.zeros((0, 1)))
        rows = min(len(a), len(b))
        compared = max(compared, rows)
        differs = np.zeros(rows, dtype=bool)
        if rows and a.shape[1] == b.shape[1]:
            left, right = a[:rows], b[:rows]
            differs = np.any((left != right) & ~(np.isnan(left) & np.isnan(right)), axis=1)
        elif rows:
            differs[:] = True
        candidates = [int(a[:rows][differs][0, 0])] if differs.any() else []
        if len(a) != len(b):
            longer = a if len(a) > len(b) else b
            candidates.append(int(longer[rows, 0]))
        if candidates and (first is None or min(candidates) < first):
            first, where = min(candidates), name
    return Divergence(first, where, compared)


class _Rows:
    """One signal of two recordings, compared row by row as their blocks come."""

    def __init__(self):
        self.held: Tuple[List[np.ndarray], List[np.ndarray]] = ([], [])
        self.counts = [0, 0]
        self.compared = 0
        self.first: Optional[int] = None       # the step of the first row that differs
        self.beyond: Optional[int] = None      # the first step the shorter one lacks
        self.ended = [False, False]

    def add(self, side: int, rows: np.ndarray) -> None:
        self.counts[side] += len(rows)
        if self.beyond is not None:
            return                             # the other ended: only counting now
        self.held[side].append(rows)
        a, b = (np.concatenate(h) if h else np.zeros((0, rows.shape[1])) for h in self.held)
        count = min(len(a), len(b))
        if count:
            if self.first is None:
                if a.shape[1] == b.shape[1]:
                    left, right = a[:count], b[:count]
                    differs = np.any((left != right) & ~(np.isnan(left) & np.isnan(right)),
                                     axis=1)
                else:
                    differs = np.ones(count, dtype=bool)
                if differs.any():
                    self.first = int(a[:count][differs][0, 0])
            self.compared += count
        self.held = ([a[count:]] if len(a) > count else [],
                     [b[count:]] if len(b) > count else [])
        if self.ended[1 - side]:
            self.end(1 - side)

    def end(self, side: int) -> None:
        """``side`` has no more rows: the other's next row, if any, is the first it lacks."""
        self.ended[side] = True
        other = self.held[1 - side]
        if self.beyond is None and other:
            self.beyond = int(other[0][0, 0])
            self.held = ([], [])


def compare_recordings(old_bag, new_bag, block_rows: int = BLOCK_ROWS) -> Divergence:
    """:func:`first_divergence` of two recordings, read side by side in blocks of steps
    (memory: a few blocks, whatever the runs' length)."""
    signals = {name: _Rows() for name in SIGNAL_ROWS}
    streams: List[Optional[Iterator]] = [signal_rows(old_bag, block_rows=block_rows),
                                         signal_rows(new_bag, block_rows=block_rows)]
    pulled = [0, 0]
    while any(stream is not None for stream in streams):
        # The side that is behind reads on, so that neither holds much of the other's.
        side = min((s for s in (0, 1) if streams[s] is not None), key=lambda s: pulled[s])
        item = next(streams[side], None)
        if item is None:
            streams[side] = None
            for rows in signals.values():
                rows.end(side)
            continue
        name, rows = item
        pulled[side] += len(rows)
        signals[name].add(side, rows)
    first, where, compared = None, '', 0
    for name in sorted(signals):
        rows = signals[name]
        compared = max(compared, rows.compared)
        candidates = [c for c in (rows.first, rows.beyond) if c is not None]
        if candidates and (first is None or min(candidates) < first):
            first, where = min(candidates), name
    return Divergence(first, where, compared)


def rerun_verdict(recorded_machine: Dict[str, str], this_machine: Dict[str, str],
                  divergence: Divergence):
    """(lines to print, whether it is a failure) of a re-run's comparison: the same numbers
    must come out on the same kind of machine; on another one they are compared up to the
    step at which they part, and that is reported, not failed."""
    differences = fingerprint_differences(recorded_machine, this_machine)
    lines = []
    if not recorded_machine:
        lines.append('machine       the recording names none (recorded before fingerprints '
                     'were stored)')
    elif differences:
        lines.append('machine       differs from the recording\'s (machine, libraries or the '
                     'suite\'s code): ' + '; '.join(
                         f'{key} {old!r} -> {new!r}' for key, (old, new) in differences.items()))
    else:
        lines.append('machine       the same as the recording\'s '
                     f"({this_machine.get('cpu', '?')}, {this_machine.get('blas_core', '?')})")
    same = bool(recorded_machine) and not differences
    if divergence.step is None:
        lines.append(f'numbers       bit for bit ({divergence.steps_compared} steps of '
                     'truth, measurement, command and diagnostics)')
        return lines, False
    if same:
        lines.append(f'numbers       DIFFER from step {divergence.step} ({divergence.signal}) '
                     'on the same kind of machine with the same libraries and code: a defect '
                     '(the same configuration and seed must give the same numbers)')
        return lines, True
    if not recorded_machine:
        lines.append(f'numbers       equal up to step {divergence.step}, not comparable after it '
                     f'({divergence.signal} parts there; the recording names no machine or '
                     'code to compare with)')
        return lines, False
    lines.append(f'numbers       equal up to step {divergence.step}, not comparable after it '
                 f'({divergence.signal} parts there; the machine, its libraries or the code '
                 'differ, so the last bits may, and the loop carries them on)')
    return lines, False
