"""PZT hysteresis: calibration, the ratio measured through the whole plant, and chatter."""

import numpy as np
import pytest

from scipy.integrate import solve_ivp

from pos_analysis.metrics import hysteresis_loops, last_cycle
from pos_plant_sim.errors import StageConfigError
from pos_plant_sim.hysteresis import (HysteresisConfig, cycle_input, hysteresis_response,
                                      loop_ratio, make_hysteresis)
from pos_plant_sim.plant import PlantConfig, StagePlant
from pos_plant_sim.drive import DriveConfig
from pos_stage_model.model import EQ27_PATHS_URAD
from pos_stage_model.units import URAD

STROKE_V = 50.0          # G_amp * u_limit: centred stack voltage at full stroke
MODELS = ('bouc_wen', 'prandtl_ishlinskii')
# The ratios docs/stage.md documents for the default configuration (ratio 0.13 at full stroke).
DOCUMENTED = {'bouc_wen': {5.0: 0.130, 1.0: 0.081},
              'prandtl_ishlinskii': {5.0: 0.130, 1.0: 0.033}}
SMALL_SIGNAL_GAIN = {'bouc_wen': 0.77, 'prandtl_ishlinskii': 0.75}


def _loop(model, amplitude_v, cycles=2, points=400):
    v = cycle_input(amplitude_v, cycles, points)
    out = hysteresis_response(model, v)
    last = slice(len(v) - 2 * points - 1, None)
    return v[last], out[last]


def test_if_a_loop_is_an_ellipse_then_the_ratio_is_the_sine_of_the_phase_lag():
    # x = sin t, y = sin(t - phi): the branches are y = x cos(phi) -/+ sqrt(1-x^2) sin(phi),
    # largest gap 2 sin(phi) at x = 0, peak-to-peak 2.
    t = np.linspace(0, 2 * np.pi, 20001)
    gap, ratio = loop_ratio(np.sin(t), np.sin(t - 0.3))
    assert gap == pytest.approx(2 * np.sin(0.3), rel=1e-6)
    assert ratio == pytest.approx(np.sin(0.3), rel=1e-6)


def _play(nu, half_width):
    """Play operator of half-width ``half_width`` from 0, sample by sample."""
    out, previous = np.empty_like(nu), 0.0
    for index, value in enumerate(nu):
        previous = min(max(previous, value - half_width), value + half_width)
        out[index] = previous
    return out


def _bouc_wen_by_ode(nu, alpha, beta, gamma, half_width=0.0):
    """w along the normalised input path ``nu`` by scipy's ODE solver (DOP853, rtol 1e-12)
    on each monotone run of ν_w = P_ε[ν]: dw/d|ν_w| = sα − β w − γ s |w|, s = sgn dν_w —
    independent of the closed form the model uses. Returns h / (g A) at the samples."""
    nu_w = _play(nu, half_width)
    w, state, start = np.zeros_like(nu), 0.0, 0
    while start < len(nu) - 1:
        direction = np.sign(nu_w[start + 1] - nu_w[start])
        end = start + 1
        while end < len(nu) - 1 and np.sign(nu_w[end + 1] - nu_w[end]) == direction:
            end += 1
        path = np.abs(nu_w[start:end + 1] - nu_w[start])
        if direction == 0:
            w[start:end + 1] = state
        else:
            solution = solve_ivp(
                lambda _, y, s=direction: [s * alpha - beta * y[0] - gamma * s * abs(y[0])],
                (0.0, path[-1]), [state], t_eval=path, method='DOP853', rtol=1e-12,
                atol=1e-15)
            w[start:end + 1] = solution.y[0]
        state, start = w[end], end
    return nu - w - alpha * (nu - nu_w)


@pytest.mark.parametrize('deadband_v', [0.0, 0.5])
def test_if_bouc_wen_is_integrated_by_scipy_then_the_model_and_its_calibration_hold(
        deadband_v):
    """The model equals the ODE at every sample (to 1e-12 of the stroke), and the ODE's own
    full-stroke loop — ascending and descending branches compared at the same inputs, no
    interpolation — has the calibrated ratio 0.13 and the input's peak-to-peak."""
    hysteresis = make_hysteresis(HysteresisConfig(
        model='bouc_wen', ratio=0.13, bouc_wen_reversal_deadband_v=deadband_v), STROKE_V)
    points = 2000
    v = cycle_input(STROKE_V, 2, points)
    model = hysteresis_response(hysteresis, v)
    shape = _bouc_wen_by_ode(v / STROKE_V, hysteresis.alpha, hysteresis.beta,
                             hysteresis.gamma, deadband_v / STROKE_V)
    ode = hysteresis.gain * STROKE_V * shape
    assert np.max(np.abs(model - ode)) <= 1e-12 * STROKE_V
    last = ode[-2 * points - 1:]                      # +A -> -A -> +A
    descending, ascending = last[:points + 1], last[points:][::-1]
    assert np.max(np.abs(descending - ascending)) / np.ptp(last) == pytest.approx(0.13,
                                                                                   abs=1e-9)
    assert np.ptp(last) == pytest.approx(2 * STROKE_V, rel=1e-9)


def test_if_prandtl_ishlinskii_cycles_at_full_stroke_then_gap_and_span_are_the_closed_form():
    """At ν = 0 the branches differ by g A k Σ 2 min(r, 1 − r); the peaks are ±g A (1 +
    k Σ (1 − r)): read off the model's outputs, not through loop_ratio."""
    n = 20
    r = np.arange(1, n) / n
    hysteresis = make_hysteresis(HysteresisConfig('prandtl_ishlinskii', 0.13, pi_operators=n),
                                 STROKE_V)
    k, g = hysteresis.weight, hysteresis.gain
    v = cycle_input(STROKE_V, 1, 400)                 # 0 -> +A -> -A -> +A
    out = hysteresis_response(hysteresis, v)
    at_zero = out[np.flatnonzero(v == 0.0)]           # start, descending, ascending
    assert at_zero[1] - at_zero[2] == pytest.approx(
        g * STROKE_V * k * np.sum(2 * np.minimum(r, 1 - r)), rel=1e-12)
    assert out.max() == pytest.approx(g * STROKE_V * (1 + k * np.sum(1 - r)), rel=1e-12)
    assert (at_zero[1] - at_zero[2]) / np.ptp(out) == pytest.approx(0.13, rel=1e-12)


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
    assert hysteresis.model == 'prandtl_ishlinskii'
    assert hysteresis.weight == pytest.approx(k, rel=1e-8)
    assert hysteresis.gain == pytest.approx(2 / (2 + k * span_per_k), rel=1e-8)


@pytest.mark.parametrize('model', MODELS)
def test_if_the_input_is_resampled_then_the_loop_is_the_same(model):
    """Rate independence: the loop depends on the input's path, not on its sampling."""
    config = HysteresisConfig(model=model, ratio=0.13)
    coarse = _loop(make_hysteresis(config, STROKE_V), STROKE_V, points=400)
    fine = _loop(make_hysteresis(config, STROKE_V), STROKE_V, points=1600)
    assert loop_ratio(*coarse)[1] == pytest.approx(loop_ratio(*fine)[1], abs=2e-3)


def _plant_loop(model, amplitude_v):
    """Two 1 Hz sine cycles of u on x through the whole plant: (u, θ, loop metrics)."""
    ts = 1e-4
    plant = StagePlant(PlantConfig(
        sample_period_s=ts, drive=DriveConfig(hysteresis=HysteresisConfig(model=model))))
    t = np.arange(int(2.0 / ts)) * ts
    u = np.zeros((t.size, 2))
    u[:, 0] = amplitude_v * np.sin(2 * np.pi * t)
    theta = plant.simulate(u)
    (loop,) = hysteresis_loops(u, theta)
    return u[:, 0], theta[:, 0], loop


def _independent_ratio(model, u_v):
    """The stacks' loop ratio over the cycle hysteresis_loops takes, from the ODE (Bouc-Wen)
    or the closed-form play operators (Prandtl-Ishlinskii, normalised input ν = u / 5 V):
    for a cycle of amplitude a, gap k Σ_{r<a} 2 min(r, a − r), span 2a + 2k Σ_{r<a} (a − r)."""
    stroke_v = STROKE_V
    hysteresis = make_hysteresis(HysteresisConfig(model=model), stroke_v)
    if model == 'prandtl_ishlinskii':
        a = np.max(np.abs(u_v)) / 5.0
        r = hysteresis.thresholds[hysteresis.thresholds < a]
        k = hysteresis.weight
        return k * np.sum(2 * np.minimum(r, a - r)) / (2 * a + 2 * k * np.sum(a - r))
    nu = 10.0 * u_v / stroke_v                        # 60 V ± 10 u: centred stack voltage
    shape = _bouc_wen_by_ode(nu, hysteresis.alpha, hysteresis.beta, hysteresis.gamma,
                             hysteresis.deadband)
    cycle = last_cycle(u_v[:-1])
    return loop_ratio(u_v[:-1][cycle], shape[:-1][cycle])[1]


@pytest.mark.parametrize('model', MODELS)
@pytest.mark.parametrize('amplitude_v', [5.0, 1.0])
def test_if_the_plant_cycles_quasi_statically_then_the_ratio_is_the_stacks_own(
        model, amplitude_v):
    """Full stroke (u from -5 to +5 V) and +/-20 % stroke, through drive, dynamics, truth:
    the ratio the stacks' loop has by an independent computation (ODE / closed form), within
    1 % (sampling and the 1 Hz dynamics); docs/stage.md's table rounds these."""
    u, _, loop = _plant_loop(model, amplitude_v)
    assert loop.input_amplitude_v == pytest.approx(amplitude_v, rel=1e-3)
    expected = _independent_ratio(model, u)
    assert loop.ratio == pytest.approx(expected, rel=0.01)
    assert round(100 * loop.ratio, 1) == pytest.approx(100 * DOCUMENTED[model][amplitude_v])


@pytest.mark.parametrize('model', MODELS)
def test_if_the_input_is_small_then_the_gain_is_the_models_small_signal_slope(model):
    """±0.04 V (0.4 V of stack voltage, inside Bouc-Wen's 0.5 V dead band and under the
    smallest play threshold, 2.5 V): the stage's gain is g (1 − α) for Bouc-Wen and g for
    Prandtl-Ishlinskii, 0.77 and 0.75 of Eq. 27 (docs/stage.md's figures)."""
    hysteresis = make_hysteresis(HysteresisConfig(model=model), STROKE_V)
    slope = (hysteresis.gain * (1 - hysteresis.alpha) if model == 'bouc_wen'
             else hysteresis.gain)
    u, theta, _ = _plant_loop(model, 0.04)
    gain = np.ptp(theta[10000:]) / np.ptp(u[10000:]) / EQ27_PATHS_URAD['xx'].dc_gain / URAD
    assert gain == pytest.approx(slope, rel=1e-4)
    assert round(gain, 2) == SMALL_SIGNAL_GAIN[model]


def _chattered(model, deadband_v):
    """Output at mid-stroke on the descending branch, before and after 2000 steps of chatter."""
    hysteresis = make_hysteresis(HysteresisConfig(
        model=model, ratio=0.13, bouc_wen_reversal_deadband_v=deadband_v), STROKE_V)
    rise_and_fall = cycle_input(STROKE_V, 1)[:401]       # 0 -> +50 V -> 0 V
    # 0.15 V rms of stack voltage: noise-driven chatter of u
    chatter = 0.15 * np.random.default_rng(7).standard_normal(2000)
    out = hysteresis_response(hysteresis, np.concatenate([rise_and_fall, chatter, [0.0]]))
    return out[len(rise_and_fall) - 1], out[-1]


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
