"""The control laws' steps, compiled (numba): the arithmetic of the numpy references.

:class:`CompiledPid` is :class:`~pos_controller.pid.IndependentPid`, and
:class:`CompiledSupervised` is :class:`~pos_controller.supervisor.SupervisedController`
(MVSTC with its recursive least squares or instrumental variables, its weighting, the B0
projection, the guard and the bumpless PID fallback), step for step with the same
operations in the same order (:mod:`pos_common.ordered`), so that each gives the same numbers
as its reference bit for bit (``test/test_kernels.py``). Both implement
:class:`~pos_controller.law.ControlLaw` and are built from a reference law before its first
step, whose configuration and initial model they take over. Kernels are compiled with
``fastmath`` off and cached on disk (``cache=True``; warmed by ``make setup``). The helpers
are inlined into the step functions (``inline='always'``, numba's IR inlining): a call
between compiled functions passes every array by value and counts its references, which
cost about a fifth of the MVSTC step; inlining changes no operation (``fastmath`` stays off,
so nothing is reassociated or fused) and the numbers stay the same bit for bit.
"""

import math
from typing import Any, List, Mapping, Sequence, Tuple

import numpy as np
from numba import njit

from pos_common.message_constants import (HEALTH_DEGRADED, HEALTH_FALLBACK, HEALTH_OK,
                                          SOURCE_MVSTC, SOURCE_OPEN_LOOP, SOURCE_PID)
from pos_controller.law import Estimates, LawOutput, SampleDefence
from pos_controller.pid import PID_TERM_LAYOUT, IndependentPid, PidGains
from pos_controller.mvstc import outlier_threshold, switch_text
from pos_controller.supervisor import (SupervisedController, hand_over, ordered_history,
                                       retune_request)
from pos_stage_model.units import URAD

__all__ = ['CompiledPid', 'CompiledSupervised', 'compiled_law']

# PID: per axis state [integral, derivative, previous measurement, has previous, P + D]
# and gains [kp, ki, kd, alpha].
_INTEGRAL, _DERIVATIVE, _PREVIOUS, _HAS_PREVIOUS, _OTHERS = range(5)
_KP, _KI, _KD, _ALPHA = range(4)

# MVSTC float settings, integer settings and counters.
(_MU2, _RHO, _RHO_EXPONENT, _FORGETTING, _NOISE_VARIANCE, _DEAD_ZONE, _B0_MIN_FRACTION,
 _MAX_COUPLING, _INSTRUMENT_RESET, _U_LIMIT, _LAST_CHANGE, _MAX_PREDICTION_ERROR,
 _MAX_JUMP, _HANDBACK_DECAY, _OBSERVER_POLE, _ALTERNATE_OBSERVER_POLE, _SWITCH_RATIO,
 _SWITCH_MIN_ERROR2, _SWITCH_RATE, _SWITCH_STEPS, _OUTLIER_THRESHOLD, _FLOAT_SLOTS) = range(22)
(_DELAY, _PAPER, _INSTRUMENTAL, _IMPLICIT, _STEPS, _SELECTED_MVSTC, _FALLEN_BACK,
 _ERROR_RUN, _SATURATED_RUN, _WAS_MVSTC, _HEALTH, _GUARD, _ERROR_STEPS,
 _SATURATED_STEPS, _UPDATES, _SWITCHING, _HOLD, _HISTORY_COUNT, _OUTLIER_WINDOW,
 _OUTLIER_WARMUP, _SINCE_OUTLIER, _OUTLIERS, _INT_SLOTS) = range(23)
_NO_REASON, _NON_FINITE, _PREDICTION, _JUMP, _SATURATION = range(5)
_ZERO_INPUT = np.zeros(2)


@njit(cache=True, error_model='numpy', inline='always')
def _pid_axis(state, gains, ts, limit, reference, measurement, terms, at):
    error = reference - measurement
    proportional = gains[_KP] * error
    if state[_HAS_PREVIOUS] == 0.0:
        state[_PREVIOUS] = measurement
        state[_HAS_PREVIOUS] = 1.0
    rate = (measurement - state[_PREVIOUS]) / ts
    alpha = gains[_ALPHA]
    state[_DERIVATIVE] = alpha * state[_DERIVATIVE] - gains[_KD] * (1.0 - alpha) * rate
    state[_PREVIOUS] = measurement
    candidate = state[_INTEGRAL] + gains[_KI] * ts * error
    others = proportional + state[_DERIVATIVE]
    demand = others + candidate
    if demand > limit and error > 0:
        candidate = max(state[_INTEGRAL], limit - others)
    elif demand < -limit and error < 0:
        candidate = min(state[_INTEGRAL], -limit - others)
    state[_INTEGRAL] = candidate
    state[_OTHERS] = others
    u = min(max(others + candidate, -limit), limit)
    terms[at] = proportional
    terms[at + 1] = candidate
    terms[at + 2] = state[_DERIVATIVE]
    return u, abs(demand) > limit


@njit(cache=True, error_model='numpy', inline='always')
def pid_update(state, gains, ts, limit, reference, measured, u, saturated, terms, at):
    """Both axes of the PID: u (2,) [V], saturated (2,), terms[at:at+6] (P, I, D per axis)."""
    for axis in range(2):
        u[axis], saturated[axis] = _pid_axis(state[axis], gains[axis], ts, limit,
                                             reference[axis], measured[axis], terms,
                                             at + 3 * axis)


@njit(cache=True, error_model='numpy', inline='always')
def _regressor(y0, y1, u_now, u_past, count, out):
    out[0], out[1], out[2], out[3] = y0[0], y0[1], y1[0], y1[1]
    out[4], out[5] = u_now[0], u_now[1]
    for lag in range(count):
        out[6 + 2 * lag] = u_past[lag, 0]
        out[7 + 2 * lag] = u_past[lag, 1]
    out[out.shape[0] - 1] = 1.0


@njit(cache=True, error_model='numpy', inline='always')
def _vecmat(x, a, out):
    for j in range(a.shape[1]):
        acc = x[0] * a[0, j]
        for i in range(1, a.shape[0]):
            acc += x[i] * a[i, j]
        out[j] = acc


@njit(cache=True, error_model='numpy', inline='always')
def _norm_rows(a, rows):
    """Frobenius norm of a[:rows] (row-major sum of squares)."""
    total = a[0, 0] * a[0, 0]
    for i in range(rows):
        for j in range(a.shape[1]):
            if i or j:
                total = total + a[i, j] * a[i, j]
    return math.sqrt(total)


@njit(cache=True, error_model='numpy', inline='always')
def _norm_difference_rows(a, b, rows):
    """Frobenius norm of (a − b)[:rows] (row-major sum of squares)."""
    first = a[0, 0] - b[0, 0]
    total = first * first
    for i in range(rows):
        for j in range(a.shape[1]):
            if i or j:
                difference = a[i, j] - b[i, j]
                total = total + difference * difference
    return math.sqrt(total)


@njit(cache=True, error_model='numpy', inline='always')
def _solve2(a00, a01, a10, a11, b0, b1):
    det = a00 * a11 - a01 * a10
    return (b0 * a11 - a01 * b1) / det, (a00 * b1 - a10 * b0) / det


@njit(cache=True, error_model='numpy', inline='always')
def _isolated_outlier(p, ints, largest):
    """RecursiveLeastSquares._isolated_outlier on the kernel's counters."""
    if p[_OUTLIER_THRESHOLD] <= 0.0:
        return False
    if largest <= p[_OUTLIER_THRESHOLD]:
        ints[_SINCE_OUTLIER] += 1
        return False
    isolated = (ints[_SINCE_OUTLIER] >= ints[_OUTLIER_WINDOW]
                and ints[_UPDATES] >= ints[_OUTLIER_WARMUP])
    ints[_SINCE_OUTLIER] = 0
    if isolated:
        ints[_OUTLIERS] += 1
    return isolated


@njit(cache=True, error_model='numpy', inline='always')
def _rls_update(theta, covariance, drift, max_diagonal, p, ints, phi, target, z, error, work,
                updated):
    """Recursive least squares (instrumental variables when z is not phi) on (theta, P);
    ``work`` rows 2-5 and ``updated`` (n, n) are scratch."""
    n = theta.shape[0]
    for m in range(2):
        acc = phi[0] * theta[0, m]
        for i in range(1, n):
            acc += phi[i] * theta[i, m]
        error[m] = target[m] - acc
    largest = max(abs(error[0]), abs(error[1]))
    if _isolated_outlier(p, ints, largest) or largest <= p[_DEAD_ZONE]:
        return
    lam = p[_FORGETTING]
    p_z, gain, phi_p, scale = work[2], work[3], work[4], work[5]
    for i in range(n):
        acc = covariance[i, 0] * z[0]
        for j in range(1, n):
            acc += covariance[i, j] * z[j]
        p_z[i] = acc
    denominator = phi[0] * p_z[0]
    for i in range(1, n):
        denominator = denominator + phi[i] * p_z[i]
    denominator = lam * p[_NOISE_VARIANCE] + denominator
    for i in range(n):
        gain[i] = p_z[i] / denominator
    _vecmat(phi, covariance, phi_p)
    for i in range(n):
        for j in range(n):
            updated[i, j] = covariance[i, j] - gain[i] * phi_p[j]
    if lam != 1.0:              # x / 1.0 is x: skipping the division changes no bit
        for i in range(n):
            for j in range(n):
                updated[i, j] = updated[i, j] / lam
    for i in range(n):
        updated[i, i] += drift[i]
    if ints[_INSTRUMENTAL] != 1:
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
    ints[_UPDATES] += 1


@njit(cache=True, error_model='numpy', inline='always')
def _b0(theta, b0_initial, ints):
    if ints[_IMPLICIT]:
        return b0_initial[0, 0], b0_initial[0, 1], b0_initial[1, 0], b0_initial[1, 1]
    return theta[4, 0], theta[5, 0], theta[4, 1], theta[5, 1]


@njit(cache=True, error_model='numpy', inline='always')
def _track_standby(phi, target, theta, switching, p, active, standby):
    """Both candidates' prediction errors of the newest measurement, averaged; the
    standby's constant follows its own residual (``active``, ``standby``: scratch (2,))."""
    n = theta.shape[0]
    rate = p[_SWITCH_RATE]
    _vecmat(phi, theta, active)
    _vecmat(phi, switching[:n], standby)
    for i in range(2):
        active[i] = target[i] - active[i]
        standby[i] = target[i] - standby[i]
    for i in range(2):
        switching[n - 1, i] = switching[n - 1, i] + rate * standby[i]
    for index in range(2):
        error = active if index == 0 else standby
        change0 = error[0] - switching[n + 2 + index, 0]
        change1 = error[1] - switching[n + 2 + index, 1]
        switching[n + 2 + index, 0], switching[n + 2 + index, 1] = error[0], error[1]
        square = (change0 * change0 + change1 * change1) * 0.5
        switching[n, index] = switching[n, index] + rate * (square - switching[n, index])


@njit(cache=True, error_model='numpy', inline='always')
def _maybe_switch(theta, covariance, b0_initial, switching, p):
    """Make the standby model the active one when it predicts clearly better."""
    n = theta.shape[0]
    active, standby = switching[n, 0], switching[n, 1]
    switching[n + 1, 1] = 0.0
    better = standby < p[_SWITCH_RATIO] * active and active > p[_SWITCH_MIN_ERROR2]
    switching[n + 4, 0] = switching[n + 4, 0] + 1.0 if better else 0.0
    if switching[n + 4, 0] < p[_SWITCH_STEPS]:
        return
    switching[n + 4, 0] = 0.0
    for i in range(n):
        for m in range(2):
            theta[i, m], switching[i, m] = switching[i, m], theta[i, m]
    for i in range(n - 1):
        for j in range(n):
            covariance[i, j] = 0.0
            covariance[j, i] = 0.0
    for r in range(2):
        for c in range(2):
            b0_initial[r, c] = theta[4 + c, r]
    switching[n, 0], switching[n, 1] = standby, active
    for m in range(2):
        switching[n + 2, m], switching[n + 3, m] = switching[n + 3, m], switching[n + 2, m]
    switching[n + 1, 0] = 1.0 - switching[n + 1, 0]
    switching[n + 1, 1] = 1.0
    p[_LAST_CHANGE] = 0.0


@njit(cache=True, error_model='numpy', inline='always')
def mvstc_begin(reference_rad, measured_rad, theta, covariance, drift, max_diagonal,
                y_history, yhat_history, u_history, b0_initial, fixed_weight, observer,
                switching, p, ints, prediction_error, demand, minimum_variance, rest, work,
                updated, before):
    """Observe y(k) [rad] (learn, remember) and propose U(k) for r(k+1) [rad] (MVSTC).
    ``observer`` (d + 3, 2): the observer's errors (rows 0, 1, newest first) and predictions
    (rows 2 .., newest first). ``switching`` (n + 5, 2): the standby model (rows 0 .. n−1),
    the mean squares of the errors' changes [active, standby] (row n), [active candidate,
    switched this step] (row n + 1), the last errors of the active and the standby model
    (rows n + 2, n + 3) and [steps in a row the standby was clearly better, 0] (row n + 4).
    ``work`` (6, n), ``updated`` (n, n) and ``before`` (n, 2) are scratch."""
    d = ints[_DELAY]
    n = theta.shape[0]
    measured_x, measured_y = measured_rad[0] * 1e6, measured_rad[1] * 1e6
    yhat_x, yhat_y = measured_x, measured_y
    learned = False
    if ints[_STEPS] >= 2 * d + 3:
        phi = work[0]
        _regressor(y_history[d], y_history[d + 1], u_history[d], u_history[d + 1:],
                   d + 1, phi)
        target = rest           # scratch until F(k) is computed below
        target[0], target[1] = measured_x, measured_y
        if ints[_IMPLICIT]:
            ud = u_history[d]
            for i in range(2):
                target[i] = target[i] + (fixed_weight[i, 0] * ud[0] + fixed_weight[i, 1] * ud[1])
        for i in range(n):
            before[i, 0], before[i, 1] = theta[i, 0], theta[i, 1]
        instrument = phi
        if ints[_INSTRUMENTAL]:
            instrument = work[1]
            _regressor(yhat_history[d], yhat_history[d + 1], u_history[d], u_history[d + 1:],
                       d + 1, instrument)
            _vecmat(instrument, theta, minimum_variance)     # the auxiliary model's output
            yhat_x, yhat_y = minimum_variance[0], minimum_variance[1]
        if ints[_SWITCHING]:
            _track_standby(phi, target, theta, switching, p, demand, minimum_variance)
        _rls_update(theta, covariance, drift, max_diagonal, p, ints, phi, target, instrument,
                    prediction_error, work, updated)
        if not ints[_IMPLICIT]:
            floor0 = p[_B0_MIN_FRACTION] * abs(b0_initial[0, 0])
            floor1 = p[_B0_MIN_FRACTION] * abs(b0_initial[1, 1])
            theta[4, 0] = max(theta[4, 0], floor0)
            theta[5, 1] = max(theta[5, 1], floor1)
            limit = p[_MAX_COUPLING] * theta[4, 0]
            theta[5, 0] = min(max(theta[5, 0], -limit), limit)
            limit = p[_MAX_COUPLING] * theta[5, 1]
            theta[4, 1] = min(max(theta[4, 1], -limit), limit)
        scale = max(_norm_rows(before, n - 1), 1e-12)
        p[_LAST_CHANGE] = _norm_difference_rows(theta, before, n - 1) / scale
        if ints[_SWITCHING]:
            _maybe_switch(theta, covariance, b0_initial, switching, p)
        learned = ints[_INSTRUMENTAL] == 1
    for i in range(y_history.shape[0] - 1, 0, -1):
        y_history[i, 0], y_history[i, 1] = y_history[i - 1, 0], y_history[i - 1, 1]
    y_history[0, 0], y_history[0, 1] = measured_x, measured_y
    last = observer.shape[0] - 1
    observer[1, 0], observer[1, 1] = observer[0, 0], observer[0, 1]
    observer[0, 0], observer[0, 1] = measured_x - observer[last, 0], measured_y - observer[last, 1]
    if not learned or max(abs(yhat_x - measured_x),
                          abs(yhat_y - measured_y)) > p[_INSTRUMENT_RESET]:
        yhat_x, yhat_y = measured_x, measured_y
    for i in range(yhat_history.shape[0] - 1, 0, -1):
        yhat_history[i, 0], yhat_history[i, 1] = yhat_history[i - 1, 0], yhat_history[i - 1, 1]
    yhat_history[0, 0], yhat_history[0, 1] = yhat_x, yhat_y
    # F(k): every term of Ŷ(k+1) but B0 U(k).
    phi = work[0]
    _regressor(y_history[0], y_history[1], _ZERO_INPUT, u_history, d + 1, phi)
    _vecmat(phi, theta, rest)
    t = p[_OBSERVER_POLE] if switching[n + 1, 0] == 0.0 else p[_ALTERNATE_OBSERVER_POLE]
    if t != 0.0:
        for i in range(2):
            rest[i] = (rest[i] + (-2.0 * t) * observer[0, i]) + (t * t) * observer[1, i]
    reference_x, reference_y = reference_rad[0] * 1e6, reference_rad[1] * 1e6
    r0, r1 = reference_x - rest[0], reference_y - rest[1]
    b00, b01, b10, b11 = _b0(theta, b0_initial, ints)
    if ints[_PAPER]:
        if ints[_IMPLICIT]:
            h00, h01, h10, h11 = theta[4, 0], theta[5, 0], theta[4, 1], theta[5, 1]
        else:
            det = b00 * b11 - b01 * b10
            mu2 = p[_MU2]
            # B0 + inv(B0)ᵀ μ²: inv(B0) = [[b11, -b01], [-b10, b00]] / det
            h00 = b00 + (b11 / det) * mu2
            h01 = b01 + (-b10 / det) * mu2
            h10 = b10 + (-b01 / det) * mu2
            h11 = b11 + (b00 / det) * mu2
        minimum_variance[0], minimum_variance[1] = _solve2(h00, h01, h10, h11, r0, r1)
        demand[0], demand[1] = minimum_variance[0], minimum_variance[1]
        return
    rho = p[_RHO]
    exponent = p[_RHO_EXPONENT]
    if exponent != 0.0:
        norm_b0 = math.sqrt(b00 * b00 + b01 * b01 + b10 * b10 + b11 * b11)
        i00, i01, i10, i11 = (b0_initial[0, 0], b0_initial[0, 1], b0_initial[1, 0],
                              b0_initial[1, 1])
        norm_initial = math.sqrt(i00 * i00 + i01 * i01 + i10 * i10 + i11 * i11)
        rho = rho * (norm_b0 / norm_initial) ** exponent
    minimum_variance[0], minimum_variance[1] = _solve2(b00, b01, b10, b11, r0, r1)
    # U_ss: (I − G0 − G1) Yr = (B0 + Σ Bj) U_ss + c
    a00 = 1.0 - theta[0, 0] - theta[2, 0]
    a01 = 0.0 - theta[1, 0] - theta[3, 0]
    a10 = 0.0 - theta[0, 1] - theta[2, 1]
    a11 = 1.0 - theta[1, 1] - theta[3, 1]
    s00 = s01 = s10 = s11 = 0.0
    for j in range(d + 2):
        s00 = s00 + theta[4 + 2 * j, 0]
        s01 = s01 + theta[5 + 2 * j, 0]
        s10 = s10 + theta[4 + 2 * j, 1]
        s11 = s11 + theta[5 + 2 * j, 1]
    c0 = (a00 * reference_x + a01 * reference_y) - theta[n - 1, 0]
    c1 = (a10 * reference_x + a11 * reference_y) - theta[n - 1, 1]
    ss0, ss1 = _solve2(s00, s01, s10, s11, c0, c1)
    demand[0] = (minimum_variance[0] + rho * ss0) / (1.0 + rho)
    demand[1] = (minimum_variance[1] + rho * ss1) / (1.0 + rho)


@njit(cache=True, error_model='numpy', inline='always')
def mvstc_finish(u, theta, u_history, observer, ints, rest, prediction):
    """Record the input applied at step k [V]; the prediction of Y(k+1) with it [µrad]."""
    for i in range(u_history.shape[0] - 1, 0, -1):
        u_history[i, 0], u_history[i, 1] = u_history[i - 1, 0], u_history[i - 1, 1]
    u_history[0, 0], u_history[0, 1] = u[0], u[1]
    ints[_STEPS] += 1
    for i in range(2):
        prediction[i] = rest[i] + (theta[4, i] * u[0] + theta[5, i] * u[1])
    for i in range(observer.shape[0] - 1, 2, -1):
        observer[i, 0], observer[i, 1] = observer[i - 1, 0], observer[i - 1, 1]
    observer[2, 0], observer[2, 1] = prediction[0], prediction[1]


@njit(cache=True, error_model='numpy')
def supervised_update(reference_rad, measured_rad, u, saturated, terms, report, theta,
                      covariance, drift, max_diagonal, y_history, yhat_history, u_history,
                      b0_initial, fixed_weight, observer, switching, p, ints, prediction_error,
                      pid_state, pid_gains, ts, handback, last_u, safe_u, safe_theta, history,
                      work, updated, before, small, saturated_pid):
    """One step of MVSTC under its guard, with the PID as bumpless fallback. ``report``
    gets (reason code, value) when the guard trips this step — the step then holds
    ``safe_u``, the last input applied while healthy (``safe_theta``: the model then), and
    the caller decides the next steps
    (:func:`pos_controller.supervisor.hand_over`) — and ``report[2:5]`` (1 + the newly
    active candidate, the mean squares of the step-to-step change of its and the other's
    prediction errors) when MVSTC switched models. ``history`` is the ring of (measurement
    [µrad], applied input [V]) the delay diagnosis reads. The arrays after ``report`` are
    :meth:`CompiledSupervised.kernel_arguments` (``work`` to ``saturated_pid``: scratch)."""
    demand, minimum_variance, rest = small[0:2], small[2:4], small[4:6]
    prediction, u_pid = small[6:8], small[8:10]
    mvstc_begin(reference_rad, measured_rad, theta, covariance, drift, max_diagonal,
                y_history, yhat_history, u_history, b0_initial, fixed_weight, observer,
                switching, p, ints, prediction_error, demand, minimum_variance, rest, work,
                updated, before)
    limit = p[_U_LIMIT]
    error = max(abs(prediction_error[0]), abs(prediction_error[1]))
    ints[_ERROR_RUN] = ints[_ERROR_RUN] + 1 if error > p[_MAX_PREDICTION_ERROR] else 0
    outside = abs(demand[0]) > limit or abs(demand[1]) > limit
    ints[_SATURATED_RUN] = ints[_SATURATED_RUN] + 1 if outside else 0
    finite = math.isfinite(demand[0]) and math.isfinite(demand[1])
    for i in range(theta.shape[0]):
        for m in range(2):
            if not math.isfinite(theta[i, m]):
                finite = False
    reason, value = _NO_REASON, 0.0
    if not finite:
        reason = _NON_FINITE
    elif ints[_ERROR_RUN] >= ints[_ERROR_STEPS]:
        reason, value = _PREDICTION, error
    elif p[_LAST_CHANGE] > p[_MAX_JUMP]:
        reason, value = _JUMP, p[_LAST_CHANGE]
    elif ints[_SATURATED_RUN] >= ints[_SATURATED_STEPS]:
        reason = _SATURATION
    active_mvstc = ints[_SELECTED_MVSTC] == 1 and ints[_FALLEN_BACK] == 0
    n = theta.shape[0]
    report[0], report[1] = 0.0, 0.0
    report[2], report[3], report[4] = 0.0, 0.0, 0.0
    if switching[n + 1, 1] != 0.0:
        report[2] = 1.0 + switching[n + 1, 0]
        report[3], report[4] = switching[n, 0], switching[n, 1]
    if reason != _NO_REASON and ints[_GUARD] and active_mvstc:
        ints[_FALLEN_BACK] = 1
        ints[_HOLD] = 1
        report[0], report[1] = reason, value
    if ints[_FALLEN_BACK]:
        ints[_HEALTH] = HEALTH_FALLBACK
    elif ints[_ERROR_RUN] or ints[_SATURATED_RUN]:
        ints[_HEALTH] = HEALTH_DEGRADED
    else:
        ints[_HEALTH] = HEALTH_OK
    pid_update(pid_state, pid_gains, ts, limit, reference_rad, measured_rad, u_pid,
               saturated_pid, terms, 4)
    active_mvstc = ints[_SELECTED_MVSTC] == 1 and ints[_FALLEN_BACK] == 0
    if ints[_FALLEN_BACK] == 1 and ints[_HOLD] == 1:
        for axis in range(2):
            u[axis], saturated[axis] = safe_u[axis], False
            pid_state[axis, _INTEGRAL] = u[axis] - pid_state[axis, _OTHERS]
    elif active_mvstc and math.isfinite(demand[0]) and math.isfinite(demand[1]):
        if ints[_WAS_MVSTC] == 0:
            handback[0], handback[1] = last_u[0] - demand[0], last_u[1] - demand[1]
        for i in range(2):
            demand[i] = demand[i] + handback[i]
            handback[i] *= p[_HANDBACK_DECAY]
            u[i] = min(max(demand[i], -limit), limit)
            saturated[i] = abs(demand[i]) > limit
        for axis in range(2):
            pid_state[axis, _INTEGRAL] = u[axis] - pid_state[axis, _OTHERS]
    else:
        for i in range(2):
            u[i], saturated[i] = u_pid[i], saturated_pid[i]
    mvstc_finish(u, theta, u_history, observer, ints, rest, prediction)
    ints[_WAS_MVSTC] = 1 if active_mvstc else 0
    last_u[0], last_u[1] = u[0], u[1]
    if ints[_HEALTH] == HEALTH_OK:
        safe_u[0], safe_u[1] = u[0], u[1]
        for i in range(theta.shape[0]):
            safe_theta[i, 0], safe_theta[i, 1] = theta[i, 0], theta[i, 1]
    row = ints[_HISTORY_COUNT] % history.shape[0]
    history[row, 0], history[row, 1] = measured_rad[0] * 1e6, measured_rad[1] * 1e6
    history[row, 2], history[row, 3] = u[0], u[1]
    ints[_HISTORY_COUNT] += 1
    terms[0], terms[1] = prediction[0], prediction[1]
    terms[2], terms[3] = minimum_variance[0], minimum_variance[1]


def _pid_arrays(pid: IndependentPid):
    state = np.zeros((2, 5))
    gains = np.zeros((2, 4))
    for axis, reference in enumerate(pid.axes):
        if reference.previous_measurement_rad is not None:
            raise ValueError('a compiled law takes over a law before its first step')
        state[axis, _INTEGRAL] = reference.integral_v
        state[axis, _DERIVATIVE] = reference.derivative_v
        _set_gains(gains, axis, reference.gains, reference.alpha)
    return state, gains


def _set_gains(gains, axis: int, axis_gains: PidGains, alpha: float) -> None:
    gains[axis] = (axis_gains.kp_v_per_rad, axis_gains.ki_v_per_rad_s,
                   axis_gains.kd_v_s_per_rad, alpha)


class CompiledPid:
    """:class:`~pos_controller.pid.IndependentPid` compiled (same numbers, same interface)."""

    source = SOURCE_PID
    health = HEALTH_OK
    term_layout = PID_TERM_LAYOUT

    def __init__(self, reference: IndependentPid):
        self._reference = reference        # its retune rules and gains arithmetic
        self.ts = reference.axes[0].ts
        self.u_limit_v = reference.axes[0].u_limit_v
        self.state, self.gains = _pid_arrays(reference)
        self._u, self._saturated = np.empty(2), np.zeros(2, dtype=np.bool_)
        self._terms = np.empty(6)
        self.defence = SampleDefence(len(PID_TERM_LAYOUT.split(',')))
        self.events: List[Tuple[str, str]] = []

    def update(self, reference_rad, measured_rad) -> LawOutput:
        held = self.defence.held(reference_rad, measured_rad, self.events)
        if held is not None:
            return held
        pid_update(self.state, self.gains, self.ts, self.u_limit_v,
                   np.asarray(reference_rad, dtype=float), np.asarray(measured_rad, dtype=float),
                   self._u, self._saturated, self._terms, 0)
        return self.defence.remember(LawOutput(self._u.copy(), list(self._saturated),
                                               self._terms.copy()))

    def take_events(self) -> List[Tuple[str, str]]:
        events, self.events = self.events, []
        return events

    def estimates(self):
        return None

    def estimates_into(self, out) -> None:
        raise TypeError('the PID has no estimator (its estimates() is None)')

    def retune(self, values: Mapping[str, Any], changed: Sequence[str]) -> None:
        self._reference.retune(values, changed)
        for axis, reference in enumerate(self._reference.axes):
            _set_gains(self.gains, axis, reference.gains, reference.alpha)


_REASONS = {
    _NON_FINITE: lambda guard, value: 'non-finite estimate or input',
    _PREDICTION: lambda guard, value: (f'prediction error {value:.1f} urad above '
                                       f'{guard.max_prediction_error_urad:g} urad for '
                                       f'{guard.error_steps} steps'),
    _JUMP: lambda guard, value: f'parameters jumped by {100 * value:.0f} % in one step',
    _SATURATION: lambda guard, value: f'input saturated for {guard.saturated_steps} steps',
}


class CompiledSupervised:
    """:class:`~pos_controller.supervisor.SupervisedController` compiled (same numbers,
    same interface, same events)."""

    def __init__(self, reference: SupervisedController):
        mvstc = reference.mvstc
        if mvstc.steps:
            raise ValueError('a compiled law takes over a law before its first step')
        self._reference = reference        # operator switches and retune rules
        config, guard = mvstc.config, reference.guard
        self.term_layout = reference.term_layout
        self.parameter_layout = mvstc.parameter_layout
        rls = mvstc.rls
        self.theta, self.covariance = rls.theta.copy(), rls.covariance.copy()
        self.drift, self.max_diagonal = rls.drift.copy(), rls.max_diagonal.copy()
        self.y_history, self.yhat_history = mvstc.y_history.copy(), mvstc.yhat_history.copy()
        self.u_history = mvstc.u_history.copy()
        self.b0_initial = mvstc.b0_initial.copy()
        self.fixed_weight = (np.zeros((2, 2)) if mvstc.fixed_weight is None
                             else mvstc.fixed_weight.copy())
        self.observer = np.concatenate([mvstc.observer_errors, mvstc.observer_predictions])
        self.switching = np.concatenate([mvstc.standby_theta, mvstc.switch_errors[None, :],
                                         np.array([[float(mvstc.candidate), 0.0]]),
                                         mvstc.previous_errors,
                                         np.array([[float(mvstc.switch_run), 0.0]])])
        self.p = np.zeros(_FLOAT_SLOTS)
        self.ints = np.zeros(_INT_SLOTS, dtype=np.int64)
        self._configure(config)
        self.p[_MAX_PREDICTION_ERROR] = guard.max_prediction_error_urad
        self.p[_MAX_JUMP] = guard.max_parameter_jump
        self.p[_HANDBACK_DECAY] = reference._handback_decay
        ints = self.ints
        ints[_DELAY] = mvstc.delay
        ints[_PAPER] = int(config.weighting == 'paper')
        ints[_INSTRUMENTAL] = int(config.estimator == 'instrumental_variable')
        ints[_IMPLICIT] = int(mvstc.fixed_weight is not None)
        ints[_SWITCHING] = int(config.model_switching)
        ints[_GUARD], ints[_ERROR_STEPS] = int(guard.enabled), guard.error_steps
        ints[_SATURATED_STEPS] = guard.saturated_steps
        self._sync_selection()
        ints[_WAS_MVSTC] = int(reference._was_active == 'mvstc')
        self.prediction_error = mvstc.prediction_error.copy()
        self.pid_state, self.pid_gains = _pid_arrays(reference.pid)
        self.ts = reference.pid.axes[0].ts
        self.handback = reference._handback_offset.copy()
        self.last_u = reference._last_u.copy()
        self.safe_u = reference._safe_u.copy()
        self.safe_theta = reference._safe_theta.copy()
        self.history = reference._history.copy()
        self.ints[_HISTORY_COUNT] = reference._history_count
        self.ints[_HOLD] = int(reference.holding)
        n = len(self.theta)
        self._work, self._updated, self._before = np.zeros((6, n)), np.zeros((n, n)), \
            np.zeros((n, 2))
        self._small, self._saturated_pid = np.zeros(10), np.zeros(2, dtype=np.bool_)
        self._u, self._saturated = np.empty(2), np.zeros(2, dtype=np.bool_)
        self._terms = np.empty(10)
        self._report = np.zeros(5)
        self.events: List[Tuple[str, str]] = []
        self.defence = SampleDefence(len(self.term_layout.split(',')))

    def kernel_arguments(self) -> tuple:
        """The arrays :func:`supervised_update` takes after ``report``."""
        return (self.theta, self.covariance, self.drift, self.max_diagonal, self.y_history,
                self.yhat_history, self.u_history, self.b0_initial, self.fixed_weight,
                self.observer, self.switching, self.p,
                self.ints, self.prediction_error, self.pid_state, self.pid_gains, self.ts,
                self.handback, self.last_u, self.safe_u, self.safe_theta, self.history,
                self._work,
                self._updated, self._before, self._small, self._saturated_pid)

    def _configure(self, config) -> None:
        p = self.p
        p[_MU2], p[_RHO], p[_RHO_EXPONENT] = config.mu**2, config.rho, config.rho_gain_exponent
        p[_FORGETTING], p[_NOISE_VARIANCE] = config.forgetting, config.noise_variance_urad2
        p[_DEAD_ZONE], p[_B0_MIN_FRACTION] = config.dead_zone_urad, config.b0_min_fraction
        p[_MAX_COUPLING], p[_INSTRUMENT_RESET] = config.max_coupling, config.instrument_reset_urad
        p[_U_LIMIT] = config.u_limit_v
        p[_OBSERVER_POLE] = config.observer_pole
        p[_ALTERNATE_OBSERVER_POLE] = config.alternate_observer_pole
        p[_SWITCH_RATIO] = config.switch_ratio
        p[_SWITCH_MIN_ERROR2] = config.switch_min_error_urad * config.switch_min_error_urad
        p[_SWITCH_RATE] = 1.0 / config.switch_time_constant_steps
        p[_SWITCH_STEPS] = float(config.switch_time_constant_steps)
        p[_OUTLIER_THRESHOLD] = outlier_threshold(config)
        self.ints[_OUTLIER_WINDOW] = config.outlier_window
        self.ints[_OUTLIER_WARMUP] = config.outlier_warmup_updates

    def _sync_selection(self) -> None:
        """The operator's choice and the fallback flag, from the reference's select()."""
        reference = self._reference
        self.ints[_SELECTED_MVSTC] = int(reference.selected == 'mvstc')
        self.ints[_FALLEN_BACK] = int(reference.fallen_back)

    @property
    def active(self) -> str:
        """'mvstc', 'pid', or 'hold' (as the reference's)."""
        if self.ints[_FALLEN_BACK] and self.ints[_HOLD]:
            return 'hold'
        return ('mvstc' if self.ints[_SELECTED_MVSTC] and not self.ints[_FALLEN_BACK]
                else 'pid')

    @property
    def source(self) -> int:
        return {'pid': SOURCE_PID, 'mvstc': SOURCE_MVSTC, 'hold': SOURCE_OPEN_LOOP}[self.active]

    @property
    def health(self) -> int:
        return int(self.ints[_HEALTH])

    @property
    def b0(self) -> np.ndarray:
        """Current B0 (2×2, µrad/V); in the implicit form, the fixed initial B0."""
        if self.ints[_IMPLICIT]:
            return self.b0_initial.copy()
        return self.theta[4:6].T.copy()

    def select(self, law: str) -> None:
        """Operator's choice ('mvstc' or 'pid'), as the reference's ``select``."""
        reference = self._reference
        reference.fallen_back = bool(self.ints[_FALLEN_BACK])
        reference.holding = bool(self.ints[_HOLD])
        reference.select(law)
        self.events.extend(reference.take_events())
        self._sync_selection()
        self.ints[_HOLD] = int(reference.holding)
        self._sync_gains()
        if law == 'mvstc':
            self.ints[_ERROR_RUN] = self.ints[_SATURATED_RUN] = 0

    def _sync_gains(self) -> None:
        """The PID's gains in the kernel's array, from the reference's axes."""
        for axis, reference in enumerate(self._reference.pid.axes):
            _set_gains(self.pid_gains, axis, reference.gains, reference.alpha)

    def schedule(self, scheduled) -> None:
        """The hand-over's decision (see the reference's ``schedule``)."""
        self._reference.schedule(scheduled)
        self.ints[_HOLD] = int(self._reference.holding)
        self._sync_gains()

    def update(self, reference_rad, measured_rad) -> LawOutput:
        held = self.defence.held(reference_rad, measured_rad, self.events)
        if held is not None:
            return held
        supervised_update(np.asarray(reference_rad, dtype=float),
                          np.asarray(measured_rad, dtype=float), self._u, self._saturated,
                          self._terms, self._report, *self.kernel_arguments())
        if self._report[2]:
            self.report_switch(*self._report[2:5])
        if self._report[0]:
            self.report_fallback(int(self._report[0]), float(self._report[1]))
        return self.defence.remember(LawOutput(self._u.copy(), list(self._saturated),
                                               self._terms.copy()))

    def report_switch(self, code: float, active: float, other: float) -> None:
        """The event of MVSTC switching models: ``code`` 1 + the new candidate, the
        mean-square prediction errors of it and of the other [µrad²] (as the reference's)."""
        self.events.append(('model_switch', switch_text(int(code) - 1, active, other)))

    def report_fallback(self, reason: int, value: float) -> None:
        """The guard tripped (reason code and value from the kernel): the hand-over, with
        the reference's rules and events."""
        reference = self._reference
        mvstc = reference.mvstc
        self.events.extend(hand_over(
            self, _REASONS[reason](reference.guard, value), self.safe_theta, mvstc.delay,
            reference.configured_gains, mvstc.sample_period_s,
            ordered_history(self.history, int(self.ints[_HISTORY_COUNT])), self.safe_u))

    def take_events(self) -> List[Tuple[str, str]]:
        events, self.events = self.events, []
        return events

    def estimates_into(self, out: np.ndarray) -> None:
        fill_estimates(self.theta, self.covariance, self.prediction_error, out)

    def estimates(self) -> Estimates:
        parameters, variances = self.theta.size, self.covariance.shape[0]
        values = np.empty(parameters + variances + 3)
        self.estimates_into(values)
        end = parameters + variances
        return Estimates(values[:parameters], self.parameter_layout, values[parameters:end],
                         float(values[end]), values[end + 1:], int(self.ints[_OUTLIERS]))

    def retune(self, values: Mapping[str, Any], changed: Sequence[str]) -> None:
        gains, mvstc_changes = retune_request(values, changed,
                                              self._reference.mvstc.config)
        if 'control_law' in changed:
            self.select(values['control_law'])
        pid = self._reference.pid
        for axis, (reference, axis_gains) in enumerate(zip(pid.axes, gains, strict=True)):
            reference.retune(axis_gains)
            _set_gains(self.pid_gains, axis, reference.gains, reference.alpha)
        self._reference.configured_gains = tuple(gains)
        if mvstc_changes:
            mvstc = self._reference.mvstc
            mvstc.retune(**mvstc_changes)
            self._configure(mvstc.config)
            if mvstc.fixed_weight is not None:
                self.fixed_weight[:] = mvstc.fixed_weight


@njit(cache=True)
def fill_estimates(theta, covariance, prediction_error, out):
    """The reference's estimates in ``write_estimates``' layout (pos_controller.law): θ
    column after column (``theta.T.ravel()``), the covariance's diagonal, its trace added
    from the first to the last, and the prediction error [µrad] in rad."""
    rows, columns = theta.shape
    k = 0
    for j in range(columns):
        for i in range(rows):
            out[k] = theta[i, j]
            k += 1
    n = covariance.shape[0]
    trace = covariance[0, 0]
    for i in range(n):
        out[k + i] = covariance[i, i]
        if i > 0:
            trace = trace + covariance[i, i]
    out[k + n] = trace
    out[k + n + 1] = prediction_error[0] * URAD
    out[k + n + 2] = prediction_error[1] * URAD


def compiled_law(law):
    """The compiled twin of a reference law before its first step (open loop has none: it
    is one multiplication, and is returned as it is)."""
    if isinstance(law, SupervisedController):
        return CompiledSupervised(law)
    if isinstance(law, IndependentPid):
        return CompiledPid(law)
    return law
