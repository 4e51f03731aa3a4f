"""The PSO (pos_design.optimise.pso) on functions with known optima, inside the box and on
its bounds, over several seeds; the helpers that report the optimum."""

import numpy as np
import pytest

from pos_design.errors import DesignInputError
from pos_design.optimise import EQ23_BOUNDS, on_bounds, pso, relative_differences

SEEDS = range(5)


@pytest.mark.parametrize('seed', SEEDS)
def test_pso_finds_an_interior_maximum(seed):
    centre = np.array([0.3, -1.2, 2.5, 0.05])

    def f(x):
        return -np.sum((x - centre) ** 2 * [1.0, 4.0, 0.5, 10.0], axis=1)
    r = pso(f, [-2, -2, -2, -2], [3, 3, 3, 3], seed=seed)
    np.testing.assert_allclose(r.x, centre, atol=1e-4)


@pytest.mark.parametrize('seed', SEEDS)
def test_pso_finds_a_maximum_on_the_bounds(seed):
    """max x0 + 2 x1 - (x2 - 0.5)^2 on [0, 1]^3: x0 = x1 = 1 (upper bounds), x2 = 0.5."""
    def f(x):
        return x[:, 0] + 2 * x[:, 1] - (x[:, 2] - 0.5) ** 2
    r = pso(f, [0, 0, 0], [1, 1, 1], seed=seed)
    assert r.x[0] == 1.0 and r.x[1] == 1.0
    assert r.x[2] == pytest.approx(0.5, abs=1e-4)


@pytest.mark.parametrize('seed', SEEDS)
def test_pso_on_a_multimodal_function(seed):
    """Rastrigin (negated), 2-D: global maximum 0 at the origin among many local ones."""
    def f(x):
        return -(20 + np.sum(x ** 2 - 10 * np.cos(2 * np.pi * x), axis=1))
    r = pso(f, [-5.12, -5.12], [5.12, 5.12], n_particles=60, iterations=300, seed=seed)
    np.testing.assert_allclose(r.x, 0.0, atol=1e-3)


def test_pso_refuses_an_empty_box():
    with pytest.raises(DesignInputError, match='lower'):
        pso(lambda x: x[:, 0], [1.0], [1.0])


def test_bounds_and_differences_reported():
    x = np.array([0.5e-3, 8.9, 1.0e-3, 1.5e-3])
    assert on_bounds(x) == {'tr_m': 'lower', 'lf_m': 'lower'}
    d = relative_differences(x * [1.0, 1.01, 1.0, 1.0], x)
    assert d['alpha_deg'] == pytest.approx(0.01)
    # a variable at 0 is compared on its range
    y = np.array([1e-3, 0.0, 2e-3, 1e-3])
    assert relative_differences(y + [0, 0.45, 0, 0], y)['alpha_deg'] == pytest.approx(
        0.45 / (EQ23_BOUNDS['alpha_deg'][1]))
