"""A compiled kernel called from Python every step, without numba's type dispatch.

A call through a numba dispatcher first works out the numba type of every argument; for a
NamedTuple of arrays (a law's or the plant's state) that runs in Python, field by field:
10-15 µs per call for the supervised law's 30-odd arrays, ten times the step itself. The
compiled overload's own entry point skips that: it unboxes the arguments for the types it
was compiled for and runs the same machine code, so the numbers are the same to the bit.

It checks nothing, so :class:`BoundEntry` keeps it for the objects it was found for (a
law's state and its buffers, whose types do not change) and its callers pass the other
arguments in the types of the first call (a vector they cannot vouch for goes through the
dispatcher).
ROS-free; under ``NUMBA_DISABLE_JIT=1`` the plain Python function is called.
"""

from typing import Any, Callable

import numpy as np

__all__ = ['compiled_entry', 'is_vector', 'BoundEntry']


def compiled_entry(dispatcher, *arguments) -> Callable:
    """The entry point of ``dispatcher``'s overload for the types of ``arguments`` (compiled,
    or loaded from numba's cache, if it is not yet); ``dispatcher`` itself when it is a
    plain function (``NUMBA_DISABLE_JIT=1``)."""
    if not hasattr(dispatcher, 'typeof_pyval'):
        return dispatcher
    return dispatcher.compile(tuple(dispatcher.typeof_pyval(value) for value in arguments))


def is_vector(value: Any) -> bool:
    """Whether ``value`` is a writable C-contiguous 1-D float64 array (what the entries'
    vectors are compiled for)."""
    return (type(value) is np.ndarray and value.ndim == 1 and value.dtype == np.float64
            and value.flags.c_contiguous and value.flags.writeable)


class BoundEntry:
    """``dispatcher`` called through the entry point found for the arguments of the first
    call after ``state`` or ``other`` became another object (a law's state with its
    buffers, the safety state: compared by identity; 40 ns, not 10 µs). The caller keeps
    the rest of the arguments to the types of that call: floats, and C-contiguous float64
    vectors (:func:`is_vector`)."""

    def __init__(self, dispatcher):
        self.dispatcher = dispatcher
        self._state = self._other = self._entry = None

    def __reduce__(self):           # pickled or copied: found again at the first call
        return BoundEntry, (self.dispatcher,)

    def __deepcopy__(self, memo):
        return BoundEntry(self.dispatcher)

    def __call__(self, state, other, *arguments):
        if state is not self._state or other is not self._other or self._entry is None:
            self._entry = compiled_entry(self.dispatcher, *arguments)
            self._state, self._other = state, other
        return self._entry(*arguments)
