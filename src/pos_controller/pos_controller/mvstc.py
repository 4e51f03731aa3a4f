"""MVSTC: the multivariable self-tuning controller of Shao et al. (2020), Eqs. 29–37.

Y = [θx, θy]ᵀ in µrad (the paper's units, inside the law), U = [ux, uy]ᵀ in V. The model, a
(d+1)-step predictor for a measurement delay of d steps (d = 0: the paper's Eq. 33)::

    Y(k+1) = G0 Y(k−d) + G1 Y(k−d−1) + B0 U(k) + Σ_{j=1}^{d+1} Bj U(k−j) + c + e(k+1)

full 2×2 blocks, c a constant (slow offsets, the stacks' hysteresis). With F(k) every term
but B0 U(k), plus t1 ε(k) + t2 ε(k−1) with the observer polynomial T = (1 − t z⁻¹)² (ε its
own prediction errors; t = ``observer_pole``, 0: the paper's C = I), and Yr(k) = r(k+1),
the one-step cost J = ‖Ŷ(k+1) − Yr(k)‖² + W(U(k)) (Eq. 31) gives (Eq. 35):

- ``weighting: paper`` (Eq. 36), W = ‖μ U‖²: H U(k) = Yr(k) − F(k), H = B0 + B0⁻ᵀ μ²;
- ``relative_steady_state``, W = ρ ‖B0 (U − U_ss)‖² with (I − G0 − G1) Yr = B(1) U_ss + c:
  U(k) = [B0⁻¹ (Yr(k) − F(k)) + ρ U_ss] / (1 + ρ), ρ = ρ0 (‖B0‖ / ‖B0 initial‖)^γ.

``form: explicit`` estimates [G0 G1 B0 … c] by RLS (:mod:`pos_controller.rls`; least squares
or instrumental variables from an auxiliary model pulled back to the measurement beyond
``instrument_reset_urad``) and projects B0 after each update (diagonal ≥
``b0_min_fraction`` of its initial value, |off-diagonal| ≤ ``max_coupling`` × diagonal);
``implicit`` (Eq. 37, paper weighting only) estimates H in B0's place from
Y(k+1) + B0⁻ᵀ μ² U(k), B0 fixed at its initial value. Initial model: ``zoh_fit``, least
squares on Eq. 27's exact ZOH (``zoh_fit_loaded``: the loaded stage's), or ``eq30_printed``,
the paper's Eq. 30 (an unstable A). Model switching: :mod:`pos_controller.switching`. Why
each choice, and what it achieves: ``docs/mvstc.md``. The step is numba kernels inlined into
the supervised law's (:func:`mvstc_begin`, :func:`mvstc_finish`), the state an
:class:`MvstcState` of arrays and records; ``test/oracles/laws.py`` is the same as matrices.
"""

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from pos_common.param_spec import parameter_fields
from pos_controller.errors import ControllerConfigError
from pos_controller.parameters import ESTIMATORS, FORMS, INITIAL_MODELS, PARAMETERS, WEIGHTINGS
from pos_controller.rls import (RLS_COUNTS, RLS_SETTINGS, norm_difference_rows, norm_rows,
                                 rls_update, vecmat)
from pos_controller.switching import (alternate_theta, fitted_model, maybe_switch, switch_text,
                                      track_standby)
from pos_stage_model.carma import printed_initial_model, regressor_names
from pos_stage_model.errors import StageModelError
from pos_stage_model.model_file import stage_model_file
from pos_stage_model.units import URAD

__all__ = ['MvstcConfig', 'MvstcState', 'mvstc_state', 'mvstc_begin', 'mvstc_finish',
           'switch_text', 'outlier_threshold', 'parameter_layout', 'MVSTC_SETTINGS',
           'MVSTC_PARAMETERS', 'MVSTC_COUNTS', 'WEIGHTINGS', 'FORMS', 'INITIAL_MODELS',
           'ESTIMATORS']

_PER_URAD = 1.0 / URAD      # rad → µrad (1.0 / 1e-6 is 1e6 exactly)
_ZERO_INPUT = np.zeros(2)


@dataclass(frozen=True)
@parameter_fields(PARAMETERS, prefix='mvstc.', error=ControllerConfigError,
                  names={'u_limit_v': 'u_limit_v'})
class MvstcConfig:
    """MVSTC settings: the parameters ``mvstc.*`` and ``u_limit_v``
    (:mod:`pos_controller.parameters`), whose descriptions give each field's meaning and
    units and whose defaults and ranges these fields take (see the module docstring)."""

    form: str
    weighting: str
    initial_model: str
    mu: float
    rho: float
    forgetting: float
    initial_covariance_y: float
    initial_covariance_u: float
    initial_covariance_c: float
    drift_y: float
    drift_u: float
    drift_c: float
    noise_variance_urad2: float
    dead_zone_urad: float
    outlier_threshold_sigma: float
    outlier_window: int
    outlier_warmup_updates: int
    b0_min_fraction: float
    max_coupling: float
    measurement_delay_steps: int
    estimator: str
    instrument_reset_urad: float
    rho_gain_exponent: float
    observer_pole: float
    model_switching: bool
    alternate_observer_pole: float
    alternate_rho: float
    switch_ratio: float
    switch_min_error_urad: float
    switch_time_constant_steps: int
    loaded_frequency_hz: float
    model_file: str
    loaded_model_file: str
    u_limit_v: float

    def __post_init__(self):
        if self.form == 'implicit' and self.weighting != 'paper':
            raise ControllerConfigError(
                "parameter 'mvstc.form' = 'implicit': needs 'mvstc.weighting' = 'paper' "
                f"(it is {self.weighting!r})")
        if self.model_switching and self.form == 'implicit':
            raise ControllerConfigError(
                "parameter 'mvstc.model_switching' = True: needs 'mvstc.form' = 'explicit' "
                "(the implicit form identifies the controller, not a model to switch)")
        if -1.0 < self.alternate_rho < 0.0:
            raise ControllerConfigError(
                f"parameter 'mvstc.alternate_rho' = {self.alternate_rho!r}: must be -1 (the "
                "same as mvstc.rho) or ≥ 0")
        if self.initial_model == 'eq30_printed' and self.measurement_delay_steps:
            raise ControllerConfigError(
                "parameter 'mvstc.initial_model' = 'eq30_printed': has no delayed form "
                "(needs 'mvstc.measurement_delay_steps' = 0)")
        if self.initial_model == 'eq30_printed' and self.model_file:
            raise ControllerConfigError(
                f"parameter 'mvstc.model_file' = {self.model_file!r}: 'mvstc.initial_model' = "
                "'eq30_printed' is the paper's printed model, fitted to no file (allowed: '', "
                "or initial_model 'zoh_fit' or 'zoh_fit_loaded')")
        for name, mounted in (('model_file', False), ('loaded_model_file', True)):
            if getattr(self, name):
                try:
                    stage_model_file(getattr(self, name), mounted, f"parameter 'mvstc.{name}'")
                except StageModelError as error:
                    raise ControllerConfigError(str(error)) from None


MVSTC_SETTINGS = RLS_SETTINGS + [
    ('delay', np.int64), ('paper', np.bool_), ('implicit', np.bool_), ('switching', np.bool_),
    ('b0_min_fraction', np.float64), ('max_coupling', np.float64),
    ('instrument_reset', np.float64), ('u_limit', np.float64), ('observer_pole', np.float64),
    ('alternate_observer_pole', np.float64), ('switch_ratio', np.float64),
    ('switch_min_error2', np.float64), ('switch_rate', np.float64), ('switch_steps', np.int64)]
"""MVSTC's fixed settings (from MvstcConfig; ``switch_min_error2`` is its square [µrad²],
``switch_rate`` 1 / switch_time_constant_steps)."""
MVSTC_PARAMETERS = [('mu2', np.float64), ('rho', np.float64), ('rho_exponent', np.float64),
                    ('forgetting', np.float64), ('fixed_weight', np.float64, (2, 2)),
                    ('alternate_rho', np.float64)]
"""MVSTC's live settings: μ², ρ, γ, λ, B0⁻ᵀ μ² of the implicit form (else 0), and the
alternate candidate's ρ (−1: ρ)."""
MVSTC_COUNTS = RLS_COUNTS + [
    ('steps', np.int64), ('last_change', np.float64), ('candidate', np.int64),
    ('switched', np.bool_), ('switch_run', np.int64), ('switch_error_active', np.float64),
    ('switch_error_standby', np.float64)]
"""Steps done, the relative change of (G, B) in the last update, the active candidate
(0: the initial model), whether it switched this step, the steps in a row the standby was
clearly better, and the mean squares of the step-to-step change of each candidate's
prediction error [µrad²]."""


class MvstcState(NamedTuple):
    """MVSTC's arrays (µrad and V, newest first): Θ (n, 2) and P (n, n), the drift Q and the
    bound on P's diagonal (n,), Y, the instruments' Ŷ (d + 3, 2) and U (2d + 4, 2) histories,
    the initial B0 (2, 2; rows = outputs), the observer's errors (2, 2) and its predictions
    of the next measurements (d + 1, 2), the standby model (n, 2) and the last prediction
    errors of [active, standby] (2, 2), the newest prediction error (2,), and scratch."""

    theta: np.ndarray
    covariance: np.ndarray
    drift: np.ndarray
    max_diagonal: np.ndarray
    y_history: np.ndarray
    yhat_history: np.ndarray
    u_history: np.ndarray
    b0_initial: np.ndarray
    observer_errors: np.ndarray
    observer_predictions: np.ndarray
    standby_theta: np.ndarray
    previous_errors: np.ndarray
    prediction_error: np.ndarray
    work: np.ndarray
    updated: np.ndarray
    before: np.ndarray


def outlier_threshold(config: MvstcConfig) -> float:
    """The RLS outlier threshold of ``config`` [µrad] (0: no outlier test)."""
    return config.outlier_threshold_sigma * math.sqrt(config.noise_variance_urad2)


def parameter_layout(delay: int) -> str:
    """Names of ``theta.T.ravel()``: output row, then regressor element."""
    return ','.join(f'{row}:{name}' for row in 'xy' for name in regressor_names(delay))


def _initial_theta(config: MvstcConfig, sample_period_s: float) -> np.ndarray:
    if config.initial_model == 'eq30_printed':
        return printed_initial_model()
    loaded = (config.loaded_frequency_hz if config.initial_model == 'zoh_fit_loaded'
              else None)
    return fitted_model(sample_period_s, config.measurement_delay_steps, loaded,
                        config.model_file, config.loaded_model_file)


def fixed_weight(b0_initial: np.ndarray, mu: float) -> np.ndarray:
    """B0⁻ᵀ μ² (the implicit form's weight; B0 inverted by its adjugate)."""
    a = b0_initial
    det = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
    inverse = np.array([[a[1, 1] / det, -a[0, 1] / det], [-a[1, 0] / det, a[0, 0] / det]])
    return inverse.T * mu**2


def write_parameters(slot: np.void, config: MvstcConfig, b0_initial: np.ndarray) -> None:
    """MVSTC's live settings of ``config`` into a parameters record."""
    slot['mu2'], slot['rho'] = config.mu**2, config.rho
    slot['alternate_rho'] = config.alternate_rho
    slot['rho_exponent'], slot['forgetting'] = config.rho_gain_exponent, config.forgetting
    slot['fixed_weight'] = (fixed_weight(b0_initial, config.mu) if config.form == 'implicit'
                            else 0.0)


def write_settings(settings: np.void, config: MvstcConfig) -> None:
    """MVSTC's fixed settings of ``config`` into a settings record."""
    values = dict(
        noise_variance=config.noise_variance_urad2, dead_zone=config.dead_zone_urad,
        outlier_threshold=outlier_threshold(config), outlier_window=config.outlier_window,
        outlier_warmup=config.outlier_warmup_updates,
        instrumental=config.estimator == 'instrumental_variable',
        delay=config.measurement_delay_steps, paper=config.weighting == 'paper',
        implicit=config.form == 'implicit', switching=config.model_switching,
        b0_min_fraction=config.b0_min_fraction, max_coupling=config.max_coupling,
        instrument_reset=config.instrument_reset_urad, u_limit=config.u_limit_v,
        observer_pole=config.observer_pole,
        alternate_observer_pole=config.alternate_observer_pole,
        switch_ratio=config.switch_ratio,
        switch_min_error2=config.switch_min_error_urad * config.switch_min_error_urad,
        switch_rate=1.0 / config.switch_time_constant_steps,
        switch_steps=config.switch_time_constant_steps)
    for name, value in values.items():
        settings[name] = value


def mvstc_state(config: MvstcConfig, sample_period_s: float) -> MvstcState:
    """MVSTC's arrays before its first step: the initial model, P0 = Q bound, zeros."""
    d = config.measurement_delay_steps
    # C order whatever the source (the printed model is not): one compiled signature.
    theta0 = np.ascontiguousarray(_initial_theta(config, sample_period_s), dtype=float)
    b0_initial = theta0[4:6].T.copy()
    inputs = 2 * (d + 2)
    rows = np.array([config.initial_covariance_y] * 4 + [config.initial_covariance_u] * inputs
                    + [config.initial_covariance_c])
    drift = np.array([config.drift_y] * 4 + [config.drift_u] * inputs + [config.drift_c])
    if config.form == 'implicit':
        # Implicit: the B0 slot holds H = B0 + B0⁻ᵀΛᵀΛ, with B0 fixed at its initial value.
        theta0[4:6] = (b0_initial + fixed_weight(b0_initial, config.mu)).T
    n = len(theta0)
    return MvstcState(
        theta=np.array(theta0, dtype=float), covariance=np.diag(rows), drift=drift,
        max_diagonal=rows.copy(), y_history=np.zeros((d + 3, 2)),
        yhat_history=np.zeros((d + 3, 2)), u_history=np.zeros((2 * d + 4, 2)),
        b0_initial=b0_initial, observer_errors=np.zeros((2, 2)),
        observer_predictions=np.zeros((d + 1, 2)),
        standby_theta=alternate_theta(config, sample_period_s, theta0),
        previous_errors=np.zeros((2, 2)), prediction_error=np.zeros(2),
        work=np.zeros((6, n)), updated=np.zeros((n, n)), before=np.zeros((n, 2)))


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _regressor(y0, y1, u_now, u_past, count, out):
    out[0], out[1], out[2], out[3] = y0[0], y0[1], y1[0], y1[1]
    out[4], out[5] = u_now[0], u_now[1]
    for lag in range(count):
        out[6 + 2 * lag] = u_past[lag, 0]
        out[7 + 2 * lag] = u_past[lag, 1]
    out[out.shape[0] - 1] = 1.0


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def solve2(a00, a01, a10, a11, b0, b1):
    """x of [[a00, a01], [a10, a11]] x = b (Cramer's rule)."""
    det = a00 * a11 - a01 * a10
    return (b0 * a11 - a01 * b1) / det, (a00 * b1 - a10 * b0) / det


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _learn(measured_x, measured_y, s, settings, p, counts, scratch0, scratch1, target):
    """Update the estimates with the newest measurement Y(k − d) [µrad]; return (whether
    the auxiliary model's output is the instrument's, its output x, y)."""
    d = settings.delay
    theta, u_history = s.theta, s.u_history
    n = theta.shape[0]
    # The regressor that predicted Y(k−d): Y(k−2d−1), Y(k−2d−2) are y_history[d], [d+1]
    # (before this step's insert); U(k−d−1) .. U(k−2d−2) are u_history[d] .. [2d+1].
    phi = s.work[0]
    _regressor(s.y_history[d], s.y_history[d + 1], u_history[d], u_history[d + 1:], d + 1,
               phi)
    target[0], target[1] = measured_x, measured_y
    if settings.implicit:
        ud = u_history[d]
        w = p.fixed_weight
        for i in range(2):
            target[i] = target[i] + (w[i, 0] * ud[0] + w[i, 1] * ud[1])
    before = s.before
    for i in range(n):
        before[i, 0], before[i, 1] = theta[i, 0], theta[i, 1]
    instrument = phi
    yhat_x, yhat_y = measured_x, measured_y
    if settings.instrumental:
        instrument = s.work[1]
        _regressor(s.yhat_history[d], s.yhat_history[d + 1], u_history[d], u_history[d + 1:],
                   d + 1, instrument)
        vecmat(instrument, theta, scratch1)     # the auxiliary model's output
        yhat_x, yhat_y = scratch1[0], scratch1[1]
    if settings.switching:
        track_standby(phi, target, s, settings, counts, scratch0, scratch1)
    rls_update(theta, s.covariance, s.drift, s.max_diagonal, p.forgetting, settings, counts,
               phi, target, instrument, s.prediction_error, s.work, s.updated)
    if not settings.implicit:           # B0 kept invertible and well conditioned
        floor0 = settings.b0_min_fraction * abs(s.b0_initial[0, 0])
        floor1 = settings.b0_min_fraction * abs(s.b0_initial[1, 1])
        theta[4, 0] = max(theta[4, 0], floor0)
        theta[5, 1] = max(theta[5, 1], floor1)
        limit = settings.max_coupling * theta[4, 0]
        theta[5, 0] = min(max(theta[5, 0], -limit), limit)
        limit = settings.max_coupling * theta[5, 1]
        theta[4, 1] = min(max(theta[4, 1], -limit), limit)
    # Relative change of the dynamics (G, B); the constant term may move fast by design.
    scale = max(norm_rows(before, n - 1), 1e-12)
    counts.last_change = norm_difference_rows(theta, before, n - 1) / scale
    if settings.switching:
        maybe_switch(s, settings, counts)
    return settings.instrumental, yhat_x, yhat_y


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _shift(history):
    for i in range(history.shape[0] - 1, 0, -1):
        history[i, 0], history[i, 1] = history[i - 1, 0], history[i - 1, 1]


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def mvstc_begin(reference_rad, measured_rad, s, settings, p, counts, demand, minimum_variance,
                rest):
    """Step k, first half: learn from y(k) [rad] and propose U(k) for r(k+1) [rad]: the
    demanded input and the minimum-variance one B0⁻¹ (Yr − F) [V], and F(k), the
    prediction of Y(k+1) without B0 U(k) [µrad] (each (2,), written)."""
    d = settings.delay
    theta, b0_initial = s.theta, s.b0_initial
    n = theta.shape[0]
    measured_x, measured_y = measured_rad[0] * _PER_URAD, measured_rad[1] * _PER_URAD
    yhat_x, yhat_y = measured_x, measured_y
    learned = False
    counts.switched = False
    if counts.steps >= 2 * d + 3:
        learned, yhat_x, yhat_y = _learn(measured_x, measured_y, s, settings, p, counts,
                                         demand, minimum_variance, rest)
    _shift(s.y_history)
    s.y_history[0, 0], s.y_history[0, 1] = measured_x, measured_y
    errors, last = s.observer_errors, s.observer_predictions.shape[0] - 1
    errors[1, 0], errors[1, 1] = errors[0, 0], errors[0, 1]
    errors[0, 0] = measured_x - s.observer_predictions[last, 0]
    errors[0, 1] = measured_y - s.observer_predictions[last, 1]
    # The auxiliary model runs on its own outputs; it is pulled back to the measurement
    # when it strays (an unstable or badly wrong model must not feed the instruments).
    if not learned or max(abs(yhat_x - measured_x),
                          abs(yhat_y - measured_y)) > settings.instrument_reset:
        yhat_x, yhat_y = measured_x, measured_y
    _shift(s.yhat_history)
    s.yhat_history[0, 0], s.yhat_history[0, 1] = yhat_x, yhat_y
    # F(k): every term of Ŷ(k+1) but B0 U(k) (the "H" slot in the implicit form).
    phi = s.work[0]
    _regressor(s.y_history[0], s.y_history[1], _ZERO_INPUT, s.u_history, d + 1, phi)
    vecmat(phi, theta, rest)
    t = settings.observer_pole if counts.candidate == 0 else settings.alternate_observer_pole
    if t != 0.0:
        for i in range(2):
            rest[i] = (rest[i] + (-2.0 * t) * errors[0, i]) + (t * t) * errors[1, i]
    reference_x, reference_y = reference_rad[0] * _PER_URAD, reference_rad[1] * _PER_URAD
    r0, r1 = reference_x - rest[0], reference_y - rest[1]
    if settings.implicit:
        b00, b01, b10, b11 = b0_initial[0, 0], b0_initial[0, 1], b0_initial[1, 0], \
            b0_initial[1, 1]
    else:
        b00, b01, b10, b11 = theta[4, 0], theta[5, 0], theta[4, 1], theta[5, 1]
    if settings.paper:
        if settings.implicit:
            h00, h01, h10, h11 = theta[4, 0], theta[5, 0], theta[4, 1], theta[5, 1]
        else:
            det = b00 * b11 - b01 * b10
            mu2 = p.mu2
            # B0 + inv(B0)ᵀ μ²: inv(B0) = [[b11, -b01], [-b10, b00]] / det
            h00 = b00 + (b11 / det) * mu2
            h01 = b01 + (-b10 / det) * mu2
            h10 = b10 + (-b01 / det) * mu2
            h11 = b11 + (b00 / det) * mu2
        minimum_variance[0], minimum_variance[1] = solve2(h00, h01, h10, h11, r0, r1)
        demand[0], demand[1] = minimum_variance[0], minimum_variance[1]
        return
    # The alternate candidate (the loaded stage's model, say) may weigh U − U_ss otherwise:
    # its B0 is 65 times smaller, and the ρ that gives one model its delay margin costs the
    # other its circle (docs/latency.md).
    rho = p.rho if counts.candidate == 0 or p.alternate_rho < 0.0 else p.alternate_rho
    exponent = p.rho_exponent
    if exponent != 0.0:            # ρ_eff = ρ (‖B0‖ / ‖B0 initial‖)^γ
        norm_b0 = math.sqrt(b00 * b00 + b01 * b01 + b10 * b10 + b11 * b11)
        i00, i01, i10, i11 = (b0_initial[0, 0], b0_initial[0, 1], b0_initial[1, 0],
                              b0_initial[1, 1])
        norm_initial = math.sqrt(i00 * i00 + i01 * i01 + i10 * i10 + i11 * i11)
        rho = rho * (norm_b0 / norm_initial) ** exponent
    minimum_variance[0], minimum_variance[1] = solve2(b00, b01, b10, b11, r0, r1)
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
    ss0, ss1 = solve2(s00, s01, s10, s11, c0, c1)
    demand[0] = (minimum_variance[0] + rho * ss0) / (1.0 + rho)
    demand[1] = (minimum_variance[1] + rho * ss1) / (1.0 + rho)


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def mvstc_finish(u, s, counts, rest, prediction):
    """Step k, second half: the input U(k) applied (ours or another law's) [V]; the
    prediction of Y(k+1) with it into ``prediction`` [µrad]."""
    _shift(s.u_history)
    s.u_history[0, 0], s.u_history[0, 1] = u[0], u[1]
    counts.steps += 1
    theta = s.theta
    for i in range(2):
        prediction[i] = rest[i] + (theta[4, i] * u[0] + theta[5, i] * u[1])
    _shift(s.observer_predictions)
    s.observer_predictions[0, 0], s.observer_predictions[0, 1] = prediction[0], prediction[1]
