"""The loop node's per-step arrays give their pages back behind the loop
(pos_realtime.memory): the resident memory falls by what was released, the rows released
read as zeros, and every other row keeps its value (ROS-free)."""

import mmap

import numpy as np
import pytest

from pos_realtime.memory import RELEASE_BYTES, ReleaseBehind


def resident_bytes() -> int:
    """This process's resident set [bytes] (/proc/self/statm, in pages)."""
    with open('/proc/self/statm') as stream:
        return int(stream.read().split()[1]) * mmap.PAGESIZE


def test_if_rows_are_released_then_their_pages_go_back_and_the_rest_is_kept():
    rows = 4_000_000                                   # 64 MB of (rows, 2) float64
    values = np.arange(2 * rows, dtype=np.float64).reshape(rows, 2) + 1.0
    flags = np.ones(rows, dtype=np.bool_)
    behind = ReleaseBehind(values, flags)
    before = resident_bytes()
    given = behind.release(rows // 2)
    after = resident_bytes()
    # Everything but the partial pages at either end of each array's released part.
    expected = rows // 2 * (16 + 1)
    assert expected - 4 * mmap.PAGESIZE <= given <= expected
    assert before - after >= 0.9 * given
    # Released rows read zero (all but a page's worth at either end of the range are
    # released); the first row not released, and all after it, are intact.
    margin = mmap.PAGESIZE // 16 + 1
    assert not values[margin:rows // 2 - margin].any()
    assert not flags[mmap.PAGESIZE + 1:rows // 2 - mmap.PAGESIZE].any()
    assert np.array_equal(values[rows // 2:],
                          np.arange(rows, 2 * rows, dtype=np.float64).reshape(-1, 2) + 1.0)
    assert flags[rows // 2:].all()
    # Asking again gives nothing back twice; less than RELEASE_BYTES more waits.
    assert behind.release(rows // 2) == 0
    assert behind.release(rows // 2 + RELEASE_BYTES // 32) == 0


def test_if_an_array_is_not_contiguous_then_it_is_refused():
    with pytest.raises(ValueError, match='not C-contiguous'):
        ReleaseBehind(np.zeros((10, 4))[:, ::2])


def test_if_asked_after_every_block_then_each_piece_goes_back_at_its_first_row():
    """The quick answer below the next piece's row changes nothing: a piece of an array goes
    back at the first row whose pages reach RELEASE_BYTES past the last piece, found here by
    trying every row with the page arithmetic, and not one row before."""
    rows = 300_000
    arrays = (np.ones((rows, 2)), np.ones(rows, dtype=np.bool_), np.ones(rows, dtype=np.int64))
    behind = ReleaseBehind(*arrays)
    done = [-(-a.ctypes.data // mmap.PAGESIZE) * mmap.PAGESIZE for a in arrays]
    every_row = np.arange(rows + 1)
    pieces = 0
    while True:
        firsts = []
        for index, array in enumerate(arrays):
            end = (array.ctypes.data + every_row * array.strides[0]) // mmap.PAGESIZE \
                * mmap.PAGESIZE
            reach = np.flatnonzero(end - done[index] >= RELEASE_BYTES)
            firsts.append(int(reach[0]) if len(reach) else None)
        due = [row for row in firsts if row is not None]
        if not due:
            break
        first = min(due)
        assert behind.release(first - 1) == 0, first
        expected = 0
        for index, array in enumerate(arrays):
            if firsts[index] == first:
                end = (array.ctypes.data + first * array.strides[0]) // mmap.PAGESIZE \
                    * mmap.PAGESIZE
                expected += end - done[index]
                done[index] = end
        assert behind.release(first) == expected, first
        pieces += 1
    assert pieces >= 5 and behind.release(rows) == 0
    assert ReleaseBehind(np.empty((0, 2)), np.empty(0)).release(10) == 0   # no rows at all
