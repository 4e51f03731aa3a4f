"""Blocks of per-step samples for the recording (ROS-free).

A node of the lockstep loop records every step, but sends its samples in blocks of many
steps (``PlantSamples``, ``ControllerSamples``): the recorder then receives a few messages
per second instead of two per step. :class:`SampleBlock` holds one block: a preallocated
row per step, columns named once, so a step costs one row write and no allocation.
"""

import array
from typing import Dict, Sequence, Tuple

import numpy as np

__all__ = ['SampleBlock', 'column_slices', 'float64_array', 'uint8_array', 'COMMAND_COLUMNS',
           'DIAGNOSTIC_HEAD']

COMMAND_COLUMNS = (('u', 2), ('saturated', 2), ('source', 1))
"""A step's command row: the drive applied [V], the law's saturation flags,
DriveCommand.SOURCE_*."""
DIAGNOSTIC_HEAD = (('health', 1), ('reference', 2), ('measured', 2))
"""A diagnostics row's first columns: the law's health, r(k+1) and y(k) [rad]; the law's
terms follow, then its estimates (``pos_controller.law.write_estimates``' layout)."""


def float64_array(values: np.ndarray) -> array.array:
    """``values`` as the ``array('d')`` a ROS ``float64[]`` field holds, without iterating."""
    result = array.array('d')
    result.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return result


def uint8_array(values: np.ndarray) -> array.array:
    """``values`` as the ``array('B')`` a ROS ``uint8[]`` field holds."""
    result = array.array('B')
    result.frombytes(np.ascontiguousarray(values, dtype=np.uint8).tobytes())
    return result


def column_slices(columns: Sequence[Tuple[str, int]]) -> Dict[str, slice]:
    """name → the slice of a row its values take, for ``columns`` (name, width) in row
    order."""
    slices, start = {}, 0
    for name, width in columns:
        slices[name] = slice(start, start + width)
        start += width
    return slices


class SampleBlock:
    """The rows of one block of consecutive steps.

    Parameters
    ----------
    columns : sequence of (name, width)
        The values of a step, in row order; a column of width w holds w values per step.
    capacity : int > 0
        Steps per block.
    """

    def __init__(self, columns: Sequence[Tuple[str, int]], capacity: int):
        if capacity < 1:
            raise ValueError(f'capacity = {capacity!r}: must be >= 1')
        self.slices: Dict[str, slice] = column_slices(columns)
        self.capacity = int(capacity)
        width = max((part.stop for part in self.slices.values()), default=0)
        self.values = np.zeros((self.capacity, width))
        self.steps = np.zeros(self.capacity, dtype=np.uint64)
        self.count = 0

    @property
    def start_step(self) -> int:
        return int(self.steps[0])

    @property
    def full(self) -> bool:
        return self.count >= self.capacity

    def row(self, step: int) -> np.ndarray:
        """The row of the next sample (a view to fill), for step ``step``."""
        index = self.count
        self.steps[index] = step
        self.count = index + 1
        return self.values[index]

    def column(self, name: str, index: int = 0) -> np.ndarray:
        """Value ``index`` of column ``name`` in the filled rows, (count,)."""
        return self.values[:self.count, self.slices[name].start + index]

    def flat(self, name: str) -> np.ndarray:
        """Every value of column ``name`` in the filled rows, step by step, (count × width,)."""
        return self.values[:self.count, self.slices[name]].ravel()

    def clear(self) -> None:
        self.count = 0
