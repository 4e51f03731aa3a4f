"""Two recordings of one configuration compared, step by step (ROS-free): ``rerun``'s verdict.

On one kind of machine with the pinned wheels a run repeats bit for bit. On another CPU
the numbers may part in the last bits (:mod:`pos_common.machine`), and an adaptive loop
carries the difference on; so the verdict says where they part and whether the machines
allow a bit-for-bit claim at all, instead of claiming either without checking.
"""

from typing import Dict, NamedTuple, Optional

import numpy as np

from pos_analysis.summary import load_signals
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


def compare_recordings(old_bag, new_bag) -> Divergence:
    """:func:`first_divergence` of two recordings."""
    return first_divergence(load_signals(old_bag), load_signals(new_bag))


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
