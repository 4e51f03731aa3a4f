"""Small linear algebra in a stated order of operations (ROS-free, numpy only).

The compiled kernels (numba) and the numpy reference implementations of the plant and the
control laws must give the same numbers bit for bit. ``a @ x`` does not promise an order:
it calls BLAS, whose kernels sum in blocks and may fuse multiplies and adds, and
``np.linalg.solve`` calls LAPACK. So the references use these instead, and the kernels
write out exactly the same loops:

- every sum runs from the first index to the last, one addition at a time;
- products are formed before they are added (no fused multiply-add: the kernels are
  compiled with ``fastmath`` off);
- 2×2 systems are solved by Cramer's rule, and inverted by the adjugate;
- ``math`` functions (glibc's, as in the kernels), not numpy's own vectorised ones, for
  exp, log, sin and asin: numpy's differ from glibc's in the last bit.

Each function works on numpy arrays and is vectorised over the dimension it does not sum.
"""

import math

import numpy as np

__all__ = ['matvec', 'vecmat', 'dot', 'total', 'norm', 'solve2', 'inv2', 'row_sums']


def matvec(a: np.ndarray, x: np.ndarray) -> np.ndarray:
    """a @ x for a (n, m) and x (m,): out[i] = (...((a[i,0] x[0] + a[i,1] x[1]) + ...)."""
    out = a[:, 0] * x[0]
    for j in range(1, a.shape[1]):
        out = out + a[:, j] * x[j]
    return out


def vecmat(x: np.ndarray, a: np.ndarray) -> np.ndarray:
    """x @ a for x (n,) and a (n, m): out[j] = (...((x[0] a[0,j] + x[1] a[1,j]) + ...)."""
    out = x[0] * a[0]
    for i in range(1, a.shape[0]):
        out = out + x[i] * a[i]
    return out


def dot(x: np.ndarray, y: np.ndarray) -> float:
    """x · y, summed from the first element to the last."""
    total = x[0] * y[0]
    for i in range(1, len(x)):
        total = total + x[i] * y[i]
    return float(total)


def total(x: np.ndarray) -> float:
    """The sum of ``x``, from the first element to the last."""
    result = x[0]
    for i in range(1, len(x)):
        result = result + x[i]
    return float(result)


def row_sums(a: np.ndarray) -> np.ndarray:
    """The sum of each row of a (n, m), column after column."""
    out = a[:, 0].copy()
    for j in range(1, a.shape[1]):
        out = out + a[:, j]
    return out


def norm(a: np.ndarray) -> float:
    """Frobenius norm: the square root of the squares summed in row-major order."""
    flat = np.ravel(a)
    total = flat[0] * flat[0]
    for i in range(1, len(flat)):
        total = total + flat[i] * flat[i]
    return math.sqrt(total)


def solve2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x with a x = b for a 2×2 a (Cramer's rule)."""
    det = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
    return np.array([(b[0] * a[1, 1] - a[0, 1] * b[1]) / det,
                     (a[0, 0] * b[1] - a[1, 0] * b[0]) / det])


def inv2(a: np.ndarray) -> np.ndarray:
    """The inverse of a 2×2 a (adjugate over determinant)."""
    det = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
    return np.array([[a[1, 1] / det, -a[0, 1] / det], [-a[1, 0] / det, a[0, 0] / det]])
