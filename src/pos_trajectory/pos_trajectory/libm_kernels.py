"""glibc's sin, cos and pow of each element of an array, compiled (numba).

Imported by :mod:`pos_trajectory.shapes` only for long arrays (a whole run's reference on the
ROS-free loop): numba's import costs about a second of CPU, which the trajectory node, whose
chunks are a thousand samples, does not pay.
"""

import math

from numba import njit
from numba.core.config import USING_SVML

__all__ = ['USING_SVML', 'sin_each', 'cos_each', 'pow_each']


@njit(cache=True, nogil=True)
def sin_each(values, out):
    for i in range(values.size):
        out[i] = math.sin(values[i])


@njit(cache=True, nogil=True)
def cos_each(values, out):
    for i in range(values.size):
        out[i] = math.cos(values[i])


@njit(cache=True, nogil=True)
def pow_each(base, values, out):
    for i in range(values.size):
        out[i] = math.pow(base, values[i])
