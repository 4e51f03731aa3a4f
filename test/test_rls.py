"""Recursive least squares against its batch forms on fixed data sets (ROS-free).

With prior (Θ0, P0), noise variance r and forgetting λ, n samples give (information form)::

    P_n⁻¹ = λⁿ P0⁻¹ + Σ_k λ^{n−k} z_k φ_kᵀ / r
    Θ_n   = P_n (λⁿ P0⁻¹ Θ0 + Σ_k λ^{n−k} z_k y_kᵀ / r)

with z = φ for least squares and z the instruments for instrumental variables: the batch
estimates computed here with numpy.linalg.solve, independently of the recursion; and the
kernel's update, sample by sample, against the oracle's (test/oracles/laws.py).
"""

from dataclasses import dataclass

import numpy as np
import pytest
from numba import njit

from oracles import laws as oracle
from pos_controller.rls import RLS_COUNTS, RLS_SETTINGS, rls_update

N_PARAMETERS, N_OUTPUTS, N_SAMPLES = 9, 2, 400


@dataclass(frozen=True)
class RlsConfig:
    """RLS settings (units follow the regressor's and the outputs').

    Attributes
    ----------
    forgetting : float in (0, 1]
    noise_variance : float > 0
        Variance r of the equation error (output units squared).
    dead_zone : float >= 0
        No update while max |ε| <= dead_zone (output units).
    outlier_threshold : float >= 0
        A sample with max |ε| above it is an outlier (output units; 0: none is).
    outlier_window : int >= 1
        An outlier is isolated (not learned) when none came in this many samples before
        it [samples].
    outlier_warmup_updates : int >= 0
        Updates before the outlier test begins (the initial model converging) [-].
    """

    forgetting: float = 1.0
    noise_variance: float = 1.0
    dead_zone: float = 0.0
    outlier_threshold: float = 0.0
    outlier_window: int = 1
    outlier_warmup_updates: int = 0


@njit(cache=True, nogil=True, error_model='numpy')
def _update(theta, covariance, drift, max_diagonal, forgetting, settings, counts, phi, target,
            z, error, work, updated):
    rls_update(theta, covariance, drift, max_diagonal, forgetting, settings[0], counts[0], phi,
               target, z, error, work, updated)


class RecursiveLeastSquares:
    """The kernel MVSTC runs (pos_controller.rls.rls_update), on its own: two outputs."""

    def __init__(self, theta0: np.ndarray, covariance0: np.ndarray, config: RlsConfig,
                 drift: np.ndarray = None, max_diagonal: np.ndarray = None,
                 instrumental: bool = False):
        n = len(theta0)
        self.config = config
        self.theta = np.array(theta0, dtype=float)
        self.covariance = np.array(covariance0, dtype=float)
        self.drift = np.zeros(n) if drift is None else np.asarray(drift, dtype=float)
        self.max_diagonal = (np.diag(self.covariance).copy() if max_diagonal is None
                             else np.asarray(max_diagonal, dtype=float))
        self.settings = np.zeros(1, np.dtype(RLS_SETTINGS))
        self.settings[0] = (config.noise_variance, config.dead_zone, config.outlier_threshold,
                            config.outlier_window, config.outlier_warmup_updates, instrumental)
        self.counts = np.zeros(1, np.dtype(RLS_COUNTS))
        self._error, self._work, self._updated = np.zeros(2), np.zeros((6, n)), np.zeros((n, n))

    @property
    def updates(self) -> int:
        return int(self.counts[0]['updates'])

    @property
    def outliers_ignored(self) -> int:
        return int(self.counts[0]['outliers'])

    def update(self, phi: np.ndarray, y: np.ndarray, instrument: np.ndarray = None
               ) -> np.ndarray:
        """One sample; return the prediction error ε (2,) made before the update. With
        ``instrument`` z (n,) the instrumental-variable form (P left unsymmetric: build
        with ``instrumental=True``): K = P z / (λ r + φᵀ P z), P ← (P − K φᵀ P) / λ + Q."""
        phi = np.asarray(phi, dtype=float)
        z = phi if instrument is None else np.asarray(instrument, dtype=float)
        _update(self.theta, self.covariance, self.drift, self.max_diagonal,
                float(self.config.forgetting), self.settings, self.counts, phi,
                np.asarray(y, dtype=float), z, self._error, self._work, self._updated)
        return self._error.copy()




def _data(seed: int, noise: float = 0.05):
    """A fixed regression: φ (n, 9) with correlated columns, Θ_true (9, 2), y = Θᵀφ + e,
    and instruments z correlated with φ but not with e."""
    rng = np.random.default_rng(seed)
    base = rng.standard_normal((N_SAMPLES, N_PARAMETERS))
    phi = base + 0.3 * np.roll(base, 1, axis=1)
    instruments = base + 0.2 * rng.standard_normal(base.shape)
    theta_true = rng.standard_normal((N_PARAMETERS, N_OUTPUTS))
    y = phi @ theta_true + noise * rng.standard_normal((N_SAMPLES, N_OUTPUTS))
    return phi, y, instruments, theta_true


def _batch(phi, y, z, theta0, covariance0, r, lam):
    n = len(phi)
    weights = lam ** (n - 1 - np.arange(n))                   # λ^{n−k}, k = 1..n
    prior = lam**n * np.linalg.inv(covariance0)
    information = prior + (z * weights[:, None]).T @ phi / r
    right = prior @ theta0 + (z * weights[:, None]).T @ y / r
    return np.linalg.solve(information, right), np.linalg.inv(information)


def _recursive(phi, y, z, theta0, covariance0, config, **kwargs):
    rls = RecursiveLeastSquares(theta0, covariance0, config,
                                max_diagonal=np.full(N_PARAMETERS, np.inf),
                                instrumental=z is not None, **kwargs)
    for k in range(len(phi)):
        rls.update(phi[k], y[k], None if z is None else z[k])
    return rls


@pytest.mark.parametrize('seed', [1, 2, 3])
@pytest.mark.parametrize('forgetting', [1.0, 0.98])
@pytest.mark.parametrize('estimator', ['least_squares', 'instrumental_variable'])
def test_if_the_recursion_runs_over_a_data_set_then_it_equals_the_batch_estimate(
        seed, forgetting, estimator):
    phi, y, instruments, _ = _data(seed)
    z = instruments if estimator == 'instrumental_variable' else None
    theta0 = np.full((N_PARAMETERS, N_OUTPUTS), 0.1)
    covariance0 = np.diag(np.linspace(1.0, 10.0, N_PARAMETERS))
    r = 0.5
    rls = _recursive(phi, y, z, theta0, covariance0, RlsConfig(forgetting, r, 0.0))
    theta, covariance = _batch(phi, y, phi if z is None else z, theta0, covariance0, r,
                               forgetting)
    np.testing.assert_allclose(rls.theta, theta, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(rls.covariance, covariance, rtol=1e-7,
                               atol=1e-12 * np.max(np.abs(covariance)))
    assert rls.updates == N_SAMPLES


def test_if_the_regressor_holds_noisy_measurements_then_iv_is_consistent_and_ls_is_not():
    """Errors-in-variables: φ = φ_true + v. LS is biased towards zero; IV with instruments
    from the noise-free regressor is not (both checked against the truth)."""
    rng = np.random.default_rng(4)
    true_phi = rng.standard_normal((20000, 2))
    theta_true = np.array([[1.5, 0.4], [-0.7, 1.1]])
    y = true_phi @ theta_true + 0.01 * rng.standard_normal((20000, 2))
    noisy_phi = true_phi + 0.5 * rng.standard_normal(true_phi.shape)
    config = RlsConfig(1.0, 1.0, 0.0)
    ls = RecursiveLeastSquares(np.zeros((2, 2)), np.eye(2) * 100, config)
    iv = RecursiveLeastSquares(np.zeros((2, 2)), np.eye(2) * 100, config, instrumental=True)
    for k in range(len(y)):
        ls.update(noisy_phi[k], y[k])
        iv.update(noisy_phi[k], y[k], instrument=true_phi[k])
    # LS attenuates by 1 / (1 + 0.25) = 0.8; IV recovers the parameters.
    np.testing.assert_allclose(ls.theta, 0.8 * theta_true, atol=0.03)
    np.testing.assert_allclose(iv.theta, theta_true, atol=0.02)


def test_if_every_error_is_inside_the_dead_zone_then_nothing_changes_and_outside_it_does():
    phi, y, _, _ = _data(5)
    theta0 = np.zeros((N_PARAMETERS, N_OUTPUTS))
    theta0[:, 0] = np.linalg.lstsq(phi, y[:, 0], rcond=None)[0]
    theta0[:, 1] = np.linalg.lstsq(phi, y[:, 1], rcond=None)[0]
    rls = RecursiveLeastSquares(theta0, np.eye(N_PARAMETERS), RlsConfig(1.0, 1.0, 0.2))
    error = y[0] - phi[0] @ theta0
    assert 0 < np.max(np.abs(error)) < 0.2
    returned = rls.update(phi[0], y[0])
    np.testing.assert_allclose(returned, error, rtol=1e-12)   # reported, not used
    assert rls.updates == 0
    np.testing.assert_array_equal(rls.theta, theta0)
    np.testing.assert_array_equal(rls.covariance, np.eye(N_PARAMETERS))
    # Just outside the band on one output: an update.
    target = phi[0] @ theta0 + np.array([0.2 + 1e-9, 0.0])
    rls.update(phi[0], target)
    assert rls.updates == 1 and not np.array_equal(rls.theta, theta0)


def test_if_parameters_drift_then_q_is_added_to_the_diagonal_after_the_update():
    """One step by hand: P1 = P0 − P0 φ φᵀ P0 / (r + φᵀ P0 φ) + Q."""
    covariance0 = np.diag([2.0, 1.0, 0.5])
    phi = np.array([1.0, -2.0, 0.5])
    drift = np.array([1e-3, 0.0, 5e-2])
    rls = RecursiveLeastSquares(np.zeros((3, 2)), covariance0, RlsConfig(1.0, 0.25, 0.0),
                                drift=drift, max_diagonal=np.full(3, 10.0))
    rls.update(phi, np.array([1.0, 0.0]))
    p_phi = covariance0 @ phi
    expected = covariance0 - np.outer(p_phi, p_phi) / (0.25 + phi @ p_phi) + np.diag(drift)
    np.testing.assert_allclose(rls.covariance, expected, rtol=1e-14)
    np.testing.assert_allclose(rls.theta[:, 0], p_phi / (0.25 + phi @ p_phi), rtol=1e-14)


def test_if_the_covariance_grows_past_its_bound_then_it_is_scaled_back_keeping_correlations():
    """Forgetting 0.5 doubles P in unexcited directions; the bound holds each P_ii at its
    maximum by scaling rows and columns, so P stays symmetric positive definite and its
    correlation matrix is unchanged."""
    rng = np.random.default_rng(6)
    bound = np.array([4.0, 4.0, 1.0])
    rls = RecursiveLeastSquares(np.zeros((3, 2)), np.eye(3), RlsConfig(0.5, 1.0, 0.0),
                                max_diagonal=bound)
    for _ in range(50):
        phi = np.array([1.0, 0.0, 0.0]) + 0.1 * rng.standard_normal(3)
        before = rls.covariance.copy()
        rls.update(phi, np.array([rng.standard_normal(), 0.0]))
        unbounded = (before - np.outer(before @ phi, phi @ before)
                     / (0.5 + phi @ before @ phi)) / 0.5
        scale = np.sqrt(np.minimum(1.0, bound / np.diag(unbounded)))
        np.testing.assert_allclose(rls.covariance, unbounded * np.outer(scale, scale),
                                   rtol=1e-12)
    assert np.all(np.diag(rls.covariance) <= bound * (1 + 1e-12))
    assert np.diag(rls.covariance)[1:] == pytest.approx(bound[1:])   # unexcited: at the bound
    np.testing.assert_array_equal(rls.covariance, rls.covariance.T)
    assert np.all(np.linalg.eigvalsh(rls.covariance) > 0)


@pytest.mark.parametrize('samples', ['clean', 'hostile', 'outliers'])
@pytest.mark.parametrize('estimator', ['least_squares', 'instrumental_variable'])
def test_if_the_kernel_runs_a_data_set_then_each_update_is_the_oracles_and_none_is_unsafe(
        estimator, samples):
    """Each sample's update (with drift, forgetting, the dead zone and the bound on P)
    equals the oracle's from the same state within 1e-9 of the largest value; hostile
    samples (a regressor of 1e300, an inf target, a NaN regressor) are skipped, nothing
    non-finite enters θ or P; isolated outliers and runs of them (the outlier test on):
    each isolated one ignored, a run learned from its second sample."""
    phi, y, instruments, _ = _data(7)
    phi, y = phi.copy(), y.copy()
    config = RlsConfig(0.995, 0.3, 0.01)
    if samples == 'hostile':
        phi[50::97] *= 1e300
        y[70::97, 0] = np.inf
        phi[90::97, 1] = np.nan
    elif samples == 'outliers':
        y[150:300:97, 1] += 40.0                 # isolated
        y[320:326] -= 40.0                       # six in a row: learned from the second
        config = RlsConfig(0.995, 0.3, 0.01, outlier_threshold=20.0, outlier_window=20,
                           outlier_warmup_updates=100)
    drift = np.linspace(1e-6, 1e-4, N_PARAMETERS)
    bound = np.full(N_PARAMETERS, 3.0)
    instrumental = estimator == 'instrumental_variable'
    rls = RecursiveLeastSquares(np.zeros((N_PARAMETERS, 2)), np.eye(N_PARAMETERS), config,
                                drift=drift, max_diagonal=bound, instrumental=instrumental)
    compared = 0
    for k in range(N_SAMPLES):
        z = instruments[k] if instrumental else phi[k]
        theta, covariance, updates = rls.theta.copy(), rls.covariance.copy(), rls.updates
        with np.errstate(over='ignore', invalid='ignore'):     # the hostile samples'
            error = rls.update(phi[k], y[k], z if instrumental else None)
            if rls.updates == updates:
                continue
            expected = oracle.rls(theta, covariance, phi[k], y[k], z, config.forgetting,
                                  config.noise_variance, drift, bound, config.dead_zone,
                                  not instrumental)
        actuals = (rls.theta, rls.covariance, error)
        for name, actual, wanted in zip(('theta', 'P', 'error'), actuals, expected, strict=True):
            np.testing.assert_allclose(actual, wanted, rtol=0,
                                       atol=1e-9 * np.max(np.abs(actual)), err_msg=(name, k))
        compared += 1
    assert compared == rls.updates > N_SAMPLES // 2
    assert np.all(np.isfinite(rls.theta)) and np.all(np.isfinite(rls.covariance))
    if samples == 'outliers':
        # Every isolated one after the warm-up, and the first of the run of six.
        assert rls.outliers_ignored == len(range(150, 300, 97)) + 1
        return
    skipped = N_SAMPLES - rls.updates
    # The inf targets and NaN regressors always; the 1e300 regressors where they overflow.
    assert skipped >= 2 * len(range(70, N_SAMPLES, 97)) if samples == 'hostile' else \
        skipped < N_SAMPLES // 10


def test_if_an_isolated_outlier_arrives_then_the_estimate_is_as_if_it_never_came():
    """After the warm-up, one sample 40 off (800 σ of the noise) changes neither θ nor P:
    bit for bit the estimator that never saw it. A lasting offset is a real change: from its
    second sample on every sample is learned, and it converges to the shifted model."""
    phi, y, _, theta_true = _data(3)
    config = RlsConfig(1.0, 0.05**2, 0.0, outlier_threshold=1.0, outlier_window=20,
                       outlier_warmup_updates=50)
    glitched, clean = y.copy(), np.delete(y, 120, axis=0)
    glitched[120, 0] += 40.0
    seen = _recursive(phi, glitched, None, np.zeros((9, 2)), np.eye(9) * 100, config)
    without = _recursive(np.delete(phi, 120, axis=0), clean, None, np.zeros((9, 2)),
                         np.eye(9) * 100, config)
    np.testing.assert_array_equal(seen.theta, without.theta)
    np.testing.assert_array_equal(seen.covariance, without.covariance)
    assert seen.outliers_ignored == 1 and without.outliers_ignored == 0
    # A real change: the offset of output 0 moves by 2 (40 σ) at sample 200 and stays.
    phi_c = np.column_stack([phi[:, :8], np.ones(N_SAMPLES)])
    shifted = phi_c @ np.vstack([theta_true[:8], np.zeros((1, 2))])
    shifted += 0.05 * np.random.default_rng(5).standard_normal(shifted.shape)
    shifted[200:, 0] += 2.0
    rls = _recursive(phi_c, shifted, None, np.zeros((9, 2)), np.eye(9) * 100, config,
                     drift=np.r_[np.zeros(8), 1e-2])
    ungated = _recursive(phi_c, shifted, None, np.zeros((9, 2)), np.eye(9) * 100,
                         RlsConfig(1.0, 0.05**2, 0.0), drift=np.r_[np.zeros(8), 1e-2])
    assert rls.outliers_ignored == 1               # the change's first sample only
    assert rls.theta[8, 0] == pytest.approx(2.0, abs=0.1)     # 2 σ of this drift's estimate
    assert rls.theta[8, 0] == pytest.approx(ungated.theta[8, 0], abs=0.005)  # 0.0022
