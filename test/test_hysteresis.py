"""PZT hysteresis: calibration, the ratio measured through the whole plant, and chatter."""

import numpy as np
import pytest

from pos_analysis.metrics import hysteresis_loops
from pos_plant_sim.errors import StageConfigError
from pos_plant_sim.hysteresis import (HysteresisConfig, PrandtlIshlinskii, cycle_input,
                                      loop_ratio, make_hysteresis)
from pos_plant_sim.plant import PlantConfig, StagePlant
from pos_plant_sim.drive import DriveConfig

STROKE_V = 50.0          # G_amp * u_limit: centred stack voltage at full stroke
MODELS = ('bouc_wen', 'prandtl_ishlinskii')
# The ratios the README documents for the default configuration (ratio 0.13 at full stroke).
DOCUMENTED = {'bouc_wen': {5.0: 0.130, 1.0: 0.080},
              'prandtl_ishlinskii': {5.0: 0.130, 1.0: 0.033}}


def _loop(model, amplitude_v, cycles=2, points=400):
    v = cycle_input(amplitude_v, cycles, points)
    out = np.array([model.apply(np.full(4, value))[0] for value in v])
    last = slice(len(v) - 2 * points - 1, None)
    return v[last], out[last]


def test_if_a_loop_is_an_ellipse_then_the_ratio_is_the_sine_of_the_phase_lag():
    # x = sin t, y = sin(t - phi): the branches are y = x cos(phi) -/+ sqrt(1-x^2) sin(phi),
    # largest gap 2 sin(phi) at x = 0, peak-to-peak 2.
    t = np.linspace(0, 2 * np.pi, 20001)
    gap, ratio = loop_ratio(np.sin(t), np.sin(t - 0.3))
    assert gap == pytest.approx(2 * np.sin(0.3), rel=1e-6)
    assert ratio == pytest.approx(np.sin(0.3), rel=1e-6)


@pytest.mark.parametrize('model', MODELS)
def test_if_a_model_is_calibrated_then_a_full_stroke_cycle_has_the_ratio_and_unit_gain(model):
    hysteresis = make_hysteresis(HysteresisConfig(model=model, ratio=0.13), STROKE_V)
    v, out = _loop(hysteresis, STROKE_V)
    assert loop_ratio(v, out)[1] == pytest.approx(0.13, abs=1e-6)
    assert np.ptp(out) == pytest.approx(np.ptp(v), rel=1e-9)   # keeps Eq. 27's average gain


def test_if_prandtl_ishlinskii_is_calibrated_then_its_weight_matches_the_closed_form():
    # Full-stroke cycle of play operators r_i = i/n (normalised): gap at nu = 0 is
    # k sum 2 min(r, 1 - r); peak-to-peak 2 + k sum 2 (1 - r). Solve ratio = 0.13 for k.
    n = 20
    r = np.arange(1, n) / n
    gap_per_k = np.sum(2 * np.minimum(r, 1 - r))
    span_per_k = np.sum(2 * (1 - r))
    k = 0.13 * 2 / (gap_per_k - 0.13 * span_per_k)
    hysteresis = make_hysteresis(HysteresisConfig('prandtl_ishlinskii', 0.13, pi_operators=n),
                                 STROKE_V)
    assert isinstance(hysteresis, PrandtlIshlinskii)
    assert hysteresis.weight == pytest.approx(k, rel=1e-8)
    assert hysteresis.gain == pytest.approx(2 / (2 + k * span_per_k), rel=1e-8)


@pytest.mark.parametrize('model', MODELS)
def test_if_the_input_is_resampled_then_the_loop_is_the_same(model):
    """Rate independence: the loop depends on the input's path, not on its sampling."""
    config = HysteresisConfig(model=model, ratio=0.13)
    coarse = _loop(make_hysteresis(config, STROKE_V), STROKE_V, points=400)
    fine = _loop(make_hysteresis(config, STROKE_V), STROKE_V, points=1600)
    assert loop_ratio(*coarse)[1] == pytest.approx(loop_ratio(*fine)[1], abs=2e-3)


@pytest.mark.parametrize('model', MODELS)
@pytest.mark.parametrize('amplitude_v', [5.0, 1.0])
def test_if_the_plant_cycles_quasi_statically_then_the_ratio_is_the_documented_one(
        model, amplitude_v):
    """Full stroke (u from -5 to +5 V) and +/-20 % stroke, through drive, dynamics, truth."""
    ts = 1e-4
    plant = StagePlant(PlantConfig(
        sample_period_s=ts, drive=DriveConfig(hysteresis=HysteresisConfig(model=model))))
    t = np.arange(int(2.0 / ts)) * ts                 # two cycles at 1 Hz
    u = np.zeros((t.size, 2))
    u[:, 0] = amplitude_v * np.sin(2 * np.pi * t)
    theta = plant.simulate(u)
    (loop,) = hysteresis_loops(u, theta)
    assert loop.input_amplitude_v == pytest.approx(amplitude_v, rel=1e-3)
    assert loop.ratio == pytest.approx(DOCUMENTED[model][amplitude_v], abs=0.01)


def _chattered(model, deadband_v):
    """Output at mid-stroke on the descending branch, before and after 2000 steps of chatter."""
    hysteresis = make_hysteresis(HysteresisConfig(
        model=model, ratio=0.13, bouc_wen_reversal_deadband_v=deadband_v), STROKE_V)
    rise_and_fall = cycle_input(STROKE_V, 1)[:401]       # 0 -> +50 V -> 0 V
    for value in rise_and_fall:
        before = hysteresis.apply(np.full(4, value))[0]
    rng = np.random.default_rng(7)
    for _ in range(2000):     # 0.15 V rms of stack voltage: noise-driven chatter of u
        hysteresis.apply(np.full(4, 0.15 * rng.standard_normal()))
    after = hysteresis.apply(np.zeros(4))[0]
    return before, after


def test_if_classic_bouc_wen_sees_chatter_then_its_hysteresis_is_wiped_out():
    before, after = _chattered('bouc_wen', 0.0)
    assert before > 6.0                    # the descending branch sits 6.6 V above v = 0
    assert abs(after) < 0.05 * before      # drained to the anhysteretic line: looks linear


@pytest.mark.parametrize('model', MODELS)
def test_if_the_suite_models_see_chatter_then_the_hysteresis_state_survives(model):
    """Dead band in front of Bouc-Wen's state (default 0.5 V); play thresholds >= 2.5 V."""
    before, after = _chattered(model, 0.5)
    assert after == pytest.approx(before, rel=0.05)


@pytest.mark.parametrize('config, match', [
    (dict(model='preisach'), "'hysteresis_model' = 'preisach': allowed one of 'none'"),
    (dict(model='bouc_wen', ratio=1.0), r"'hysteresis_ratio' = 1.0: allowed a double in "
                                        r'\[0, 0.5\]'),
    (dict(model='bouc_wen', bouc_wen_beta=0.1, bouc_wen_gamma=0.5), r'beta > \|gamma\|'),
])
def test_if_a_hysteresis_setting_is_invalid_then_one_clear_error_names_it(config, match):
    with pytest.raises(StageConfigError, match=match):
        HysteresisConfig(**config)
