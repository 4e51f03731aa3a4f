"""Recursive least squares for several outputs sharing one regressor (ROS-free).

Model: y(k) = Θᵀ φ(k) + e(k), Θ ∈ R^{n×m} (one column per output), φ ∈ Rⁿ, with the
parameters drifting as random walks of covariance Q per step and e of variance r (the
Kalman-filter view of RLS). Each sample::

    ε   = y − Θᵀ φ                          prediction error (m,)
    K   = P φ / (λ r + φᵀ P φ)
    Θ  ← Θ + K εᵀ
    P  ← (P − K φᵀ P) / λ + Q

with forgetting factor λ ∈ (0, 1] (1 = none). Forgetting alone inflates P in every direction
the data do not excite — a 1 Hz circle excites few — until an estimate bursts; Q instead
lets each parameter drift at its own rate (fast for an offset, slow for the dynamics), and P
stays bounded. Safeguards (their reasons: docs/mvstc.md): P symmetrised for least squares
(not for instruments, whose P is not symmetric: the recursion is then exactly the batch IV
estimate), each P_ii bounded by ``max_diagonal`` (rows and columns scaled, P stays positive
definite); a dead zone; isolated outliers (max |ε| above ``outlier_threshold`` with none in
the ``outlier_window`` samples before, after ``outlier_warmup_updates`` updates) not
learned; no update that would make θ or P non-finite.

The update is one numba kernel (:func:`rls_update`), inlined into MVSTC's step
(:mod:`pos_controller.mvstc`; ``test/test_rls.py`` runs it on its own). Its
settings and counters are records read by field name (``RLS_SETTINGS``, ``RLS_COUNTS``:
a law's records hold these fields among their own). Sums run from the first index to the
last, one addition at a time (the shipped numbers depend on that order).
"""

import math
import numpy as np
from numba import njit

__all__ = ['rls_update', 'vecmat', 'norm_rows',
           'norm_difference_rows', 'RLS_SETTINGS',
           'RLS_COUNTS']

RLS_SETTINGS = [('noise_variance', np.float64), ('dead_zone', np.float64),
                ('outlier_threshold', np.float64), ('outlier_window', np.int64),
                ('outlier_warmup', np.int64), ('instrumental', np.bool_)]
"""r, the dead zone [output units] and the outlier test: a sample whose max |ε| is above
``outlier_threshold`` (0: none is) is not learned if none came in ``outlier_window``
samples before it, once ``outlier_warmup`` updates are done; and whether the
covariance is left unsymmetric (instrumental variables)."""
RLS_COUNTS = [('updates', np.int64), ('since_outlier', np.int64), ('outliers', np.int64)]
"""Updates made, samples since the last outlier, isolated outliers not learned."""


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def vecmat(x, a, out):
    """out = x @ a (x (n,), a (n, m)), each sum from the first index to the last."""
    for j in range(a.shape[1]):
        acc = x[0] * a[0, j]
        for i in range(1, a.shape[0]):
            acc += x[i] * a[i, j]
        out[j] = acc


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def norm_rows(a, rows):
    """Frobenius norm of a[:rows] (row-major sum of squares)."""
    total = a[0, 0] * a[0, 0]
    for i in range(rows):
        for j in range(a.shape[1]):
            if i or j:
                total = total + a[i, j] * a[i, j]
    return math.sqrt(total)


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def norm_difference_rows(a, b, rows):
    """Frobenius norm of (a − b)[:rows] (row-major sum of squares)."""
    first = a[0, 0] - b[0, 0]
    total = first * first
    for i in range(rows):
        for j in range(a.shape[1]):
            if i or j:
                difference = a[i, j] - b[i, j]
                total = total + difference * difference
    return math.sqrt(total)


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _isolated_outlier(settings, counts, largest):
    """Whether a sample of max |ε| = ``largest`` is an isolated outlier (not learned)."""
    if settings.outlier_threshold <= 0.0:
        return False
    if largest <= settings.outlier_threshold:
        counts.since_outlier += 1
        return False
    isolated = (counts.since_outlier >= settings.outlier_window
                and counts.updates >= settings.outlier_warmup)
    counts.since_outlier = 0
    if isolated:
        counts.outliers += 1
    return isolated


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def rls_update(theta, covariance, drift, max_diagonal, forgetting, settings, counts, phi,
               target, z, error, work, updated):
    """One sample: ε = target − Θᵀφ into ``error`` (m,), then (unless it is skipped) Θ and
    P updated in place, with the instruments ``z`` (``phi`` itself for least squares).
    ``settings``/``counts``: records with RLS_SETTINGS'/RLS_COUNTS' fields; ``work`` rows
    2-5 and ``updated`` (n, n) are scratch."""
    n = theta.shape[0]
    for m in range(2):
        acc = phi[0] * theta[0, m]
        for i in range(1, n):
            acc += phi[i] * theta[i, m]
        error[m] = target[m] - acc
    largest = max(abs(error[0]), abs(error[1]))
    if _isolated_outlier(settings, counts, largest) or largest <= settings.dead_zone:
        return
    lam = forgetting
    p_z, gain, phi_p, scale = work[2], work[3], work[4], work[5]
    for i in range(n):
        acc = covariance[i, 0] * z[0]
        for j in range(1, n):
            acc += covariance[i, j] * z[j]
        p_z[i] = acc
    denominator = phi[0] * p_z[0]
    for i in range(1, n):
        denominator = denominator + phi[i] * p_z[i]
    denominator = lam * settings.noise_variance + denominator
    for i in range(n):
        gain[i] = p_z[i] / denominator
    vecmat(phi, covariance, phi_p)
    for i in range(n):
        for j in range(n):
            updated[i, j] = covariance[i, j] - gain[i] * phi_p[j]
    if lam != 1.0:              # x / 1.0 is x: skipping the division changes no bit
        for i in range(n):
            for j in range(n):
                updated[i, j] = updated[i, j] / lam
    for i in range(n):
        updated[i, i] += drift[i]
    if not settings.instrumental:
        for i in range(n):
            for j in range(i + 1, n):   # 0.5 (P + P^T), the diagonal unchanged (exactly)
                value = 0.5 * (updated[i, j] + updated[j, i])
                updated[i, j] = value
                updated[j, i] = value
    above = False
    for i in range(n):
        if updated[i, i] > max_diagonal[i]:
            above = True
    if above:
        for i in range(n):
            scale[i] = math.sqrt(min(1.0, max_diagonal[i] / max(updated[i, i], 1e-300)))
        for i in range(n):
            for j in range(n):
                updated[i, j] *= scale[i] * scale[j]
    # Nothing non-finite enters theta or P: an update that would make one is skipped.
    for i in range(n):
        for m in range(2):
            if not math.isfinite(theta[i, m] + gain[i] * error[m]):
                return
        for j in range(n):
            if not math.isfinite(updated[i, j]):
                return
    for i in range(n):
        for m in range(2):
            theta[i, m] += gain[i] * error[m]
        for j in range(n):
            covariance[i, j] = updated[i, j]
    counts.updates += 1
