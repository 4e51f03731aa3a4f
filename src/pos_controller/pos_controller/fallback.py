"""What the guard may hand the stage to (ROS-free).

When the guard trips, the PID takes over only if its loop is stable on the plant as known
then: MVSTC's last healthy model Θ, unless the record of the last 0.2 s (measurements and
inputs) is fitted far better (``RECORD_BETTER`` of the rms residual) by least squares of
Y(k+1) = G0 Y(k) + G1 Y(k−1) + B0 U(k−d) + B1 U(k−d−1) + c for some delay d = 0 … 4
(:func:`record_model`; then the PID must be stable on that fit, over the whole record and
its newest ``MIN_RECORD_STEPS``). The gains: the configured ones or the largest 2⁻ᵏ of them
(k ≤ 20) whose full 2×2 closed loop (the PID as implemented) is stable with the gains
``GAIN_MARGIN`` times larger; if none is, or no estimate is finite, the guard holds the last
healthy input. The margins measured on the shipped models: docs/mvstc.md.

The best-fitting delay is also the guard's diagnosis (:func:`likely_measurement_delay`):
when it is not the configured one, the event names it and the parameter that sets it.
"""

from dataclasses import dataclass
from typing import Callable, Optional, Sequence, Tuple

import numpy as np

from pos_controller.pid import PidGains
from pos_stage_model.units import URAD

__all__ = ['ScheduledGains', 'recursion_radius', 'closed_loop_radius', 'record_model',
           'record_radius', 'schedule_pid', 'likely_measurement_delay', 'MAX_HALVINGS',
           'MIN_RECORD_STEPS', 'GAIN_MARGIN', 'RECORD_BETTER', 'model_residual']

MAX_HALVINGS = 20
MIN_RECORD_STEPS = 500
RECORD_BETTER = 0.25
GAIN_MARGIN = 4.0
"""The scheduled gains times this must still be stable on the model (12 dB of gain margin):
a fit from 0.2 s of a failing loop is not exact (at the antenna's mount, without the margin,
a third of the seeds got gains unstable on the real stage)."""


@dataclass(frozen=True)
class ScheduledGains:
    """The PID the guard hands over to: gains per axis, their scale, the loop's radius."""

    gains: Tuple[PidGains, PidGains]
    scale: float
    pole_radius: float


def recursion_radius(a: Sequence[np.ndarray], b: Sequence[np.ndarray], measured_lag: int,
                     gains: Sequence[PidGains], sample_period_s: float) -> float:
    """Spectral radius of both PIDs in closed loop with the linear recursion

        Z(k+1) = Σ_i a[i] Z(k−i) + Σ_j b[j] U(k−j)     (2×2 matrices; Z µrad, U V)

    the PID measuring Z(k − ``measured_lag``) (r = 0). State: Z(k) … Z(k−p+1), U(k−1) …
    U(k−q+1) and per axis the PID's integral [V], derivative [V] and last measurement [rad].
    """
    ts = sample_period_s
    p_lags = max(len(a), measured_lag + 1)
    q_lags = max(len(b) - 1, 1)
    u0 = 2 * p_lags
    pid0 = u0 + 2 * q_lags
    n = pid0 + 6
    closed = np.zeros((n, n))
    u_rows = np.zeros((2, n))      # the PID's u(k) over the state
    for axis, axis_gains in enumerate(gains):
        alpha = axis_gains.derivative_filter_s / (axis_gains.derivative_filter_s + ts)
        integral, derivative, previous = pid0 + 3 * axis, pid0 + 3 * axis + 1, pid0 + 3 * axis + 2
        y = np.zeros(n)
        y[2 * measured_lag + axis] = URAD
        new_integral = -axis_gains.ki_v_per_rad_s * ts * y
        new_integral[integral] += 1.0
        rate = axis_gains.kd_v_s_per_rad * (1 - alpha) / ts
        new_derivative = -rate * y
        new_derivative[derivative] += alpha
        new_derivative[previous] += rate
        u_rows[axis] = -axis_gains.kp_v_per_rad * y + new_integral + new_derivative
        closed[integral] = new_integral
        closed[derivative] = new_derivative
        closed[previous] = y
    for row in range(2):
        for i, a_i in enumerate(a):
            closed[row, 2 * i:2 * i + 2] += a_i[row]
        closed[row] += b[0][row] @ u_rows
        for j in range(1, len(b)):
            closed[row, u0 + 2 * (j - 1):u0 + 2 * j] += b[j][row]
    for j in range(1, p_lags):          # Z(k−j+1) becomes Z(k−j)
        closed[2 * j:2 * j + 2, 2 * (j - 1):2 * j] = np.eye(2)
    closed[u0:u0 + 2] = u_rows          # U(k) becomes U(k−1)
    for j in range(1, q_lags):
        closed[u0 + 2 * j:u0 + 2 * j + 2, u0 + 2 * (j - 1):u0 + 2 * j] = np.eye(2)
    return float(np.max(np.abs(np.linalg.eigvals(closed))))


def closed_loop_radius(theta: np.ndarray, delay: int, gains: Sequence[PidGains],
                       sample_period_s: float) -> float:
    """Spectral radius of both PIDs in closed loop with MVSTC's model ``theta`` (the
    (d+1)-step predictor of the module docstring, the PID measuring Y(k−d))."""
    zero = np.zeros((2, 2))
    a = [zero] * delay + [theta[0:2].T, theta[2:4].T]
    b = [theta[4 + 2 * j:6 + 2 * j].T for j in range(delay + 2)]
    return recursion_radius(a, b, delay, gains, sample_period_s)


def record_model(measured_urad: np.ndarray, applied_v: np.ndarray, delay: int
                 ) -> Tuple[np.ndarray, float]:
    """(Θ, rms residual [µrad]) of the least-squares fit, on a record, of
    Y(k+1) = G0 Y(k) + G1 Y(k−1) + B0 U(k−d) + B1 U(k−d−1) + c; Θ rows as φ =
    [Y(k); Y(k−1); U(k−d); U(k−d−1); 1].

    ``measured_urad`` (N, 2) are the measurements of steps k (µrad) and ``applied_v`` (N, 2)
    the inputs of the same steps [V]: a sensor that lags by d samples shows Y(k) = θ(k − d),
    and the inputs then act d samples later in the record. Rows with a non-finite value are
    left out; with fewer than ten rows per parameter left, Θ is NaN and the residual inf.
    """
    y, u = np.asarray(measured_urad, float), np.asarray(applied_v, float)
    start = delay + 1
    k = np.arange(start, len(y) - 1)
    phi = np.column_stack([y[k], y[k - 1], u[k - delay], u[k - delay - 1], np.ones(len(k))])
    target = y[k + 1]
    # A sample the sensor lost (NaN, inf) drops the rows it is in, not the whole fit.
    finite = np.all(np.isfinite(phi), axis=1) & np.all(np.isfinite(target), axis=1)
    if np.count_nonzero(finite) < phi.shape[1] * 10:
        return np.full((phi.shape[1], 2), np.nan), float('inf')
    phi, target = phi[finite], target[finite]
    solution, *_ = np.linalg.lstsq(phi, target, rcond=None)
    return solution, float(np.sqrt(np.mean((target - phi @ solution) ** 2)))


def model_residual(theta: np.ndarray, delay: int, measured_urad: np.ndarray,
                   applied_v: np.ndarray) -> float:
    """RMS one-step residual [µrad] of MVSTC's model ``theta`` (the (d+1)-step predictor)
    on a record (as :func:`record_model`'s), its constant refitted to the record as the
    record's own fit has one; inf if nothing is finite."""
    y, u = np.asarray(measured_urad, float), np.asarray(applied_v, float)
    d = delay
    k = np.arange(d + 2, len(y) - d - 1)
    # Y(k+1) is measured at step k + 1 + d; Y(k−d) = y[k], the newest measurement at k.
    phi = np.column_stack([y[k], y[k - 1], u[k]] + [u[k - j] for j in range(1, d + 2)]
                          + [np.ones(len(k))])
    residual = y[k + 1 + d] - phi @ theta
    finite = np.all(np.isfinite(residual), axis=1)
    if not np.any(finite):
        return float('inf')
    residual = residual[finite]
    return float(np.sqrt(np.mean((residual - residual.mean(axis=0)) ** 2)))


def record_radius(theta: np.ndarray, delay: int, gains: Sequence[PidGains],
                  sample_period_s: float) -> float:
    """Spectral radius of both PIDs on a :func:`record_model` fit with input delay d."""
    zero = np.zeros((2, 2))
    b = [zero] * delay + [theta[4:6].T, theta[6:8].T]
    return recursion_radius([theta[0:2].T, theta[2:4].T], b, 0, gains, sample_period_s)


def schedule_pid(radius: Callable[[Sequence[PidGains]], float], gains: Sequence[PidGains],
                 gain_margin: float = GAIN_MARGIN) -> Optional[ScheduledGains]:
    """The largest 2⁻ᵏ scale (k = 0 … ``MAX_HALVINGS``) of ``gains`` whose loop is stable by
    ``radius(gains)`` (a closed loop's spectral radius) with the gains ``gain_margin`` times
    larger still stable (a gain margin against the model's error); None if there is none.
    The returned radius is the scheduled loop's own."""
    for halvings in range(MAX_HALVINGS + 1):
        scale = 0.5 ** halvings
        margin = radius(tuple(g.scaled(scale * gain_margin) for g in gains))
        if not (np.isfinite(margin) and margin < 1.0):
            continue
        scaled = tuple(axis_gains.scaled(scale) for axis_gains in gains)
        value = radius(scaled)
        if np.isfinite(value) and value < 1.0:
            return ScheduledGains(scaled, scale, value)
    return None


def likely_measurement_delay(measured_urad: np.ndarray, applied_v: np.ndarray,
                             max_delay: int = 4) -> Tuple[int, np.ndarray]:
    """(best d, rms residual per d = 0 … ``max_delay`` [µrad]) of :func:`record_model`."""
    residuals = np.array([record_model(measured_urad, applied_v, d)[1]
                          for d in range(max_delay + 1)])
    return int(np.argmin(residuals)), residuals
