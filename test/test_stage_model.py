"""The plant with hysteresis off is exactly the ZOH of Eq. 27; Eq. 28's misprints are pinned."""

import numpy as np
import pytest
from scipy import signal

from pos_plant_sim.plant import PlantConfig, StagePlant
from pos_stage_model.model import EQ27_PATHS_URAD, EQ28_PRINTED, PATHS, path_zoh_coefficients
from pos_stage_model.units import URAD

TS = 1e-4


def scipy_response(u: np.ndarray) -> np.ndarray:
    """θ [rad] for input u (N, 2) [V], each path discretised by scipy.signal.cont2discrete."""
    theta = np.zeros_like(u)
    for name in PATHS:
        path = EQ27_PATHS_URAD[name]
        num, den, _ = signal.cont2discrete(([path.gain * URAD], [1.0, path.a1, path.a0]), TS,
                                           method='zoh')
        row, column = (0 if name[0] == 'x' else 1), (0 if name[1] == 'x' else 1)
        theta[:, row] += signal.lfilter(num.ravel(), den, u[:, column])
    return theta


def test_if_hysteresis_is_off_then_plant_equals_scipy_zoh_of_eq27():
    rng = np.random.default_rng(7)
    u = np.cumsum(rng.normal(0.0, 0.3, size=(3000, 2)), axis=0).clip(-4.5, 4.5)
    plant = StagePlant(PlantConfig(sample_period_s=TS))
    ours = plant.simulate(u)
    reference = scipy_response(u)
    assert np.max(np.abs(ours - reference)) <= 1e-9 * np.max(np.abs(reference))


def test_if_a_constant_input_is_held_then_tilt_settles_at_eq27_dc_gains():
    plant = StagePlant(PlantConfig(sample_period_s=TS))        # 20 s of it
    plant.simulate(np.tile([1.0, 0.0], (200_000, 1)))
    theta = plant.outputs().theta_rad[None, :]
    # Gxx(0) = 4.788e9 / 1.99e7, Gyx(0) = 5.681e7 / 1.97e7 [µrad/V]
    np.testing.assert_allclose(theta[-1] / URAD, [4.788e9 / 1.99e7, 5.681e7 / 1.97e7],
                               rtol=1e-6)


def test_if_u_exceeds_the_limit_then_the_plant_saturates_it():
    saturated = StagePlant(PlantConfig(sample_period_s=TS)).simulate(np.tile([9.0, -7.0],
                                                                             (500, 1)))
    at_limit = StagePlant(PlantConfig(sample_period_s=TS)).simulate(np.tile([5.0, -5.0],
                                                                            (500, 1)))
    np.testing.assert_array_equal(saturated, at_limit)


# Where the printed Eq. 28 differs from the exact ZOH by more than its own rounding
# (paper digest, section 3).
MISPRINTS = {('xx', 'a2'): 0.99289, ('xy', 'a1'): -1.80193, ('xy', 'b2'): 0.33462,
             ('yx', 'b1'): 0.27860}


def _decimals(value: float) -> int:
    text = repr(value)
    return len(text.split('.')[1]) if '.' in text else 0


def test_eq28_as_printed_differs_from_the_exact_zoh_exactly_where_the_digest_says():
    mismatches = {}
    for name in PATHS:
        b, a = path_zoh_coefficients(EQ27_PATHS_URAD[name], TS)
        exact = {'b1': b[0], 'b2': b[1], 'a1': a[1], 'a2': a[2]}
        (pb1, pb2), (pa1, pa2) = EQ28_PRINTED[name]
        printed = {'b1': pb1, 'b2': pb2, 'a1': pa1, 'a2': pa2}
        for key, value in printed.items():
            half_unit = 0.5 * 10.0 ** -max(_decimals(value), 2)
            if abs(exact[key] - value) > half_unit + 1e-12:
                mismatches[(name, key)] = exact[key]
    assert set(mismatches) == set(MISPRINTS)
    for key, value in MISPRINTS.items():
        assert mismatches[key] == pytest.approx(value, abs=5e-6)


def test_exact_zeros_sit_just_inside_the_unit_circle_but_printed_gyx_zero_is_outside():
    for name in PATHS:
        b, _ = path_zoh_coefficients(EQ27_PATHS_URAD[name], TS)
        assert -b[1] / b[0] == pytest.approx(-0.9976, abs=6e-4)
    (b1, b2), _ = EQ28_PRINTED['yx']
    assert -b2 / b1 == pytest.approx(-1.0043, abs=1e-4)


def test_if_paths_are_scaled_then_gain_frequency_and_damping_move_by_their_factors():
    """scaled_model: each path's DC gain, natural frequency and damping ratio are multiplied
    by exactly its factors (a closed form of the second-order path)."""
    from pos_stage_model.model import PathScales, eq27_model, scaled_model
    nominal = eq27_model()
    scales = PathScales(gain=(1.1, 0.9, 1.0, 0.95), frequency=(0.92, 1.05, 1.0, 1.08),
                        damping=(1.2, 0.8, 1.0, 0.9))
    scaled = scaled_model(nominal, scales)
    for index, name in enumerate(PATHS):
        before, after = nominal.paths[name], scaled.paths[name]
        assert after.dc_gain == pytest.approx(before.dc_gain * scales.gain[index], rel=1e-12)
        assert after.natural_frequency_hz == pytest.approx(
            before.natural_frequency_hz * scales.frequency[index], rel=1e-12)
        assert after.damping_ratio == pytest.approx(
            before.damping_ratio * scales.damping[index], rel=1e-12)


def test_if_a_perturbation_is_drawn_then_every_factor_is_within_p_and_the_seed_repeats_it():
    from pos_plant_sim.plant import plant_config_from_file
    from harness import ROOT
    configs = [plant_config_from_file(ROOT / 'config/plant.yaml', 1e-4, seed=seed,
                                      overrides={'model_perturbation_percent': 10.0})
               for seed in (1, 1, 2)]
    draws = [c.effective_path_scales() for c in configs]
    factors = np.array([draws[0].gain, draws[0].frequency, draws[0].damping])
    assert np.all(np.abs(factors - 1.0) <= 0.1) and np.ptp(factors) > 0.05
    assert draws[0] == draws[1] and draws[0] != draws[2]
    # The perturbed stage's xx path rings where its frequency factor says.
    plant = StagePlant(configs[0])
    poles = np.abs(np.angle(np.linalg.eigvals(plant.unloaded_model.ad[:2, :2]))) / (2 * np.pi
                                                                                   * 1e-4)
    expected = EQ27_PATHS_URAD['xx'].natural_frequency_hz * draws[0].frequency[0]
    assert poles.max() == pytest.approx(expected * np.sqrt(1 - (
        EQ27_PATHS_URAD['xx'].damping_ratio * draws[0].damping[0]) ** 2), rel=1e-9)


def test_if_the_path_factors_are_not_four_then_the_plant_refuses_them():
    from pos_plant_sim.errors import StageConfigError
    from pos_plant_sim.plant import plant_config_from_file
    from harness import ROOT
    with pytest.raises(StageConfigError, match=r'path gain scales = \[1.0, 1.0, 1.0\]: must be '
                                               r'4 positive factors'):
        plant_config_from_file(ROOT / 'config/plant.yaml', 1e-4,
                               overrides={'path_gain_scale': [1.0, 1.0, 1.0]})


@pytest.mark.parametrize('a1, a0', [(71.38, 1.99e7),        # Eq. 27 xx: ζ = 0.008
                                    (2 * 0.7 * 4000.0, 4000.0**2),   # well damped
                                    (2 * 4000.0, 4000.0**2),         # critically damped
                                    (2 * 3.0 * 4000.0, 4000.0**2)])  # overdamped
def test_if_a_path_is_held_then_the_closed_form_equals_scipys_matrix_exponential(a1, a0):
    """The scalar ZOH (no BLAS) against expm of the augmented matrix, an independent
    computation: equal to the last bits of each entry's scale."""
    from scipy.linalg import expm

    from pos_stage_model.model import SecondOrderPath, path_zoh
    path = SecondOrderPath(4.788e9, a1, a0)
    augmented = np.zeros((3, 3))
    augmented[:2, :2] = [[0.0, 1.0], [-a0, -a1]]
    augmented[1, 2] = path.gain
    exact = expm(augmented * TS)
    ad, bd = path_zoh(path, TS)
    np.testing.assert_allclose(np.array(ad), exact[:2, :2],
                               atol=4e-15 * np.max(np.abs(exact[:2, :2])), rtol=0)
    np.testing.assert_allclose(np.array(bd), exact[:2, 2],
                               atol=4e-15 * np.max(np.abs(exact[:2, 2])), rtol=0)


def test_if_the_initial_model_is_fitted_in_scalar_code_then_it_is_numpys_least_squares():
    """The BLAS-free Householder least squares of the CARMA fit equals LAPACK's on the same
    data, to 1e-12 of the largest coefficient (test_mvstc.py checks the fit's predictions)."""
    from pos_stage_model.carma import _least_squares
    rng = np.random.default_rng(3)
    a = rng.standard_normal((500, 6)) @ np.diag([1.0, 1e2, 1e-2, 3.0, 1.0, 7.0])
    b = a @ rng.standard_normal((6, 2)) + 1e-3 * rng.standard_normal((500, 2))
    lapack, *_ = np.linalg.lstsq(a, b, rcond=None)
    np.testing.assert_allclose(_least_squares(a, b), lapack, rtol=0,
                               atol=1e-12 * np.max(np.abs(lapack)))


def test_if_the_last_bits_are_perturbed_then_by_at_most_that_much_and_reproducibly(
        monkeypatch):
    from pos_stage_model.carma import fit_initial_model
    from pos_stage_model.errors import StageModelError
    from pos_stage_model.model import discretize, eq27_model
    from pos_stage_model.perturbation import PERTURB_VARIABLE, perturb_last_bits
    monkeypatch.delenv(PERTURB_VARIABLE, raising=False)    # off, even under make test-perturbed
    plain = discretize(eq27_model(), TS)
    theta = fit_initial_model(TS)
    values = np.arange(1.0, 7.0)
    assert perturb_last_bits(values, 'x') is values          # off: the very same numbers
    monkeypatch.setenv(PERTURB_VARIABLE, '1e-12')
    moved = discretize(eq27_model(), TS)
    moved_theta = fit_initial_model(TS)
    for before, after in ((plain.ad, moved.ad), (plain.bd, moved.bd), (theta, moved_theta)):
        relative = np.abs(after - before) / np.where(before == 0, 1.0, np.abs(before))
        assert np.all(relative <= 1e-12) and np.count_nonzero(relative) > 0
        assert np.all(after[before == 0] == 0)
    np.testing.assert_array_equal(discretize(eq27_model(), TS).ad, moved.ad)   # repeatable
    for bad in ('big', '-1e-12', '1e-3', 'nan'):
        monkeypatch.setenv(PERTURB_VARIABLE, bad)
        with pytest.raises(StageModelError, match=PERTURB_VARIABLE):
            perturb_last_bits(values, 'x')
