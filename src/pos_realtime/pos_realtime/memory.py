"""Memory a long run gives back: the pages of per-step arrays behind the loop (ROS-free).

The loop node keeps its run's per-step arrays (the reference, the truth, the measurement and
the drive, the lateness, I/O latency and missed flags) at their step's index, as the
compiled kernels address them: 81 bytes a step, 463 MiB for ten minutes at 10 kHz, growing
with the run.
Rows the loop and the executor will not read again are handed back to the kernel
(``madvise(MADV_DONTNEED)`` on the whole pages they cover): the mapping stays, so the
kernels' indices do not change, and the rows read as zeros afterwards. Linux only (the
suite's platform).
"""

import ctypes
import mmap
from typing import List, Tuple

import numpy as np

__all__ = ['ReleaseBehind', 'RELEASE_BYTES']

_LIBC = ctypes.CDLL(None, use_errno=True)
_LIBC.madvise.argtypes = (ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int)
_MADV_DONTNEED = 4
_PAGE = mmap.PAGESIZE
RELEASE_BYTES = 1 << 20
"""Pages are handed back in pieces of at least this many bytes (1 MiB): a system call per
MiB of a run, none for a short one."""


class ReleaseBehind:
    """Hands back the pages of C-contiguous arrays that hold only rows below a row index.

    ``release(row)``: rows ``0 … row − 1`` of every array are read by no one again. Only the
    whole pages inside an array's own buffer are given back (never a page it shares with
    anything else), each once."""

    def __init__(self, *arrays: np.ndarray):
        for array in arrays:
            if not array.flags.c_contiguous:
                raise ValueError('ReleaseBehind: an array that is not C-contiguous')
        # (base address, rows, bytes a row) per array, read once: ``array.ctypes`` builds
        # an object on each access, and the loop thread asks after every block.
        self._arrays: List[Tuple[int, int, int]] = [
            (array.ctypes.data, len(array), array.strides[0] if array.ndim else array.itemsize)
            for array in arrays]
        self._keep = list(arrays)      # the buffers stay mapped while this hands them back
        self._done = [-(-base // _PAGE) * _PAGE for base, _, _ in self._arrays]
        """Per array: the address below which its pages were handed back."""
        self._next_row = self._first_row_to_release()

    def _first_row_to_release(self) -> float:
        """The lowest ``row`` at which :meth:`release` hands back a piece of some array
        (its rows reach :data:`RELEASE_BYTES` past what was handed back)."""
        return min((-(-(done + RELEASE_BYTES - base) // row_bytes) if length and row_bytes
                    else np.inf            # no rows (numpy gives an empty array strides 0)
                    for done, (base, length, row_bytes) in zip(self._done, self._arrays,
                                                                 strict=True)), default=np.inf)

    def release(self, row: int) -> int:
        """Hand back the whole pages below ``row`` (rows) of every array; the bytes given
        back by this call. Below the next piece's row it returns at once: the loop thread
        asks after every block, in the hand-over before the next block's first step."""
        if row < self._next_row:
            return 0
        given = 0
        for index, (base, length, row_bytes) in enumerate(self._arrays):
            rows = max(0, min(int(row), length))
            end = (base + rows * row_bytes) // _PAGE * _PAGE
            start = self._done[index]
            if end - start < RELEASE_BYTES:
                continue
            if _LIBC.madvise(ctypes.c_void_p(start), ctypes.c_size_t(end - start),
                             _MADV_DONTNEED) == 0:
                self._done[index] = end
                given += end - start
        self._next_row = self._first_row_to_release()
        return given
