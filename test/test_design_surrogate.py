"""The LS-SVR of Eqs. 9-15 (pos_design.surrogate) against its own equations, scikit-learn's
KernelRidge at the same hyper-parameters, brute-force leave-one-out, and the shipped data's
validation points (acceptance: full-scale error <= 10 % per element)."""

import numpy as np
import pytest
from sklearn.kernel_ridge import KernelRidge

from pos_design.design import sklearn_check
from pos_design.errors import DesignInputError
from pos_design.surrogate import LSSVR, full_scale_error, loo_residuals, rbf_kernel, \
    shipped_surrogate

SEEDS = range(5)


def _sample(seed, n=25):
    rng = np.random.default_rng(seed)
    x = rng.uniform(size=(n, 2))
    y = np.sin(3 * x[:, 0]) + x[:, 1] ** 2 + 2.0 + 0.01 * rng.standard_normal(n)
    return x, y, rng


@pytest.fixture(scope='module')
def surrogates():
    return shipped_surrogate('RA'), shipped_surrogate('FH')


@pytest.mark.parametrize('seed', SEEDS)
def test_lssvr_solves_the_bordered_system_of_eq13(seed):
    x, y, _ = _sample(seed)
    model = LSSVR(sigma=0.5, c=1e3).fit(x, y)
    n = len(y)
    a = np.zeros((n + 1, n + 1))
    a[0, 1:] = a[1:, 0] = 1.0
    a[1:, 1:] = rbf_kernel(x, x, 0.5) + np.eye(n) / 1e3
    sol = np.linalg.solve(a, np.concatenate([[0.0], y]))
    assert model.bias_ == pytest.approx(sol[0], rel=1e-10)
    np.testing.assert_allclose(model.alpha_, sol[1:], rtol=1e-8, atol=1e-12)
    assert abs(model.alpha_.sum()) < 1e-9  # Eq. 12: sum of the multipliers is zero


@pytest.mark.parametrize('seed', SEEDS)
def test_lssvr_equals_kernel_ridge_with_the_same_hyperparameters(seed):
    """KernelRidge has no bias: on y - b, with b the LS-SVR's, its dual coefficients are the
    LS-SVR's multipliers and its predictions plus b the LS-SVR's."""
    x, y, rng = _sample(seed)
    sigma, c = 0.4, 1e2
    model = LSSVR(sigma, c).fit(x, y)
    krr = KernelRidge(alpha=1 / c, kernel='rbf', gamma=1 / sigma ** 2).fit(x, y - model.bias_)
    np.testing.assert_allclose(krr.dual_coef_, model.alpha_, rtol=1e-7, atol=1e-10)
    xt = rng.uniform(size=(50, 2))
    np.testing.assert_allclose(krr.predict(xt) + model.bias_, model.predict(xt), rtol=1e-9)


@pytest.mark.parametrize('seed', SEEDS)
def test_closed_form_leave_one_out_equals_refits(seed):
    x, y, _ = _sample(seed, n=12)
    r = loo_residuals(x, y, 0.6, 1e2)
    brute = [y[k] - LSSVR(0.6, 1e2).fit(np.delete(x, k, 0), np.delete(y, k)).predict(
        x[k:k + 1])[0] for k in range(len(y))]
    np.testing.assert_allclose(r, brute, rtol=1e-7, atol=1e-12)


def test_a_constant_is_all_bias():
    x = np.random.default_rng(3).uniform(size=(10, 2))
    model = LSSVR(0.5, 10.0).fit(x, np.full(10, 4.2))
    assert model.bias_ == pytest.approx(4.2, rel=1e-12)
    assert np.max(np.abs(model.alpha_)) < 1e-10


def test_full_scale_error_by_hand():
    # errors 0.1 and -0.3 on a span of 4 - 1 = 3: 10 %
    assert full_scale_error([1.1, 2.0, 3.7], [1.0, 2.0, 4.0]) == pytest.approx(10.0)


def test_bad_hyperparameters_are_refused():
    with pytest.raises(DesignInputError, match='sigma'):
        LSSVR(0.0, 1.0)
    with pytest.raises(DesignInputError, match='c = -1'):
        LSSVR(1.0, -1.0)


def test_validation_full_scale_error_at_most_10_percent(surrogates):
    for s in surrogates:
        errors = s.validation_errors()
        assert len(errors) == {'RA': 10, 'FH': 8}[s.part]
        worst = max(errors.values())
        assert worst <= 10.0, f'{s.part}: {worst:.2f} %'


def test_sklearn_agrees_on_the_shipped_surrogates(surrogates):
    # measured 0.05 % of full scale: the chosen C reach 1e10, where the kernel systems are
    # ill-conditioned and two solvers part in the fourth digit
    for s in surrogates:
        assert sklearn_check(s) < 0.5


def test_surrogate_reproduces_its_training_data(surrogates):
    for s in surrogates:
        c = s.compliance(s.x_train)
        for i, j in s.elements:
            assert full_scale_error(c[:, i, j], s.c_train[:, i, j]) < 5.0
