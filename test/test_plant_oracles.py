"""The compiled plant step by step against the numpy oracle (test/oracles/plant.py).

From each recorded state of runs over seeds 1–10 and every configuration the stage has
(hysteresis none / Bouc-Wen / Prandtl-Ishlinskii, creep on and off, base vibration tones
and noise, sensor noise, quantisation, delay 0 and 3, a drive delay of a fraction of a period,
of whole periods and of both, the antenna mounted mid-run, the
amplifier's bandwidth and slew, commands beyond the limit and non-finite), the oracle's
next step equals the compiled one within 1e-9 of each signal's largest value in the run.
"""

import numpy as np
import pytest

from harness import ROOT
from oracles import plant as oracle
from pos_plant_sim.hysteresis import (HysteresisConfig, calibration, hysteresis_response,
                                      make_hysteresis)
from pos_plant_sim.plant import StagePlant, plant_config_from_file

TS = 1e-4
STEPS = 100
VIBRATION = {'vibration_tone_amplitudes_x_urad': [2.0, 1.0, 0.5],
             'vibration_tone_amplitudes_y_urad': [1.0, 0.0, 3.0]}
CONFIGURATIONS = {
    'none': {'hysteresis_model': 'none', 'vibration_noise_rms_urad': 0.4,
             'creep_per_decade': 0.02},
    'bouc_wen_everything': dict(VIBRATION, hysteresis_model='bouc_wen',
                                creep_per_decade=0.02, vibration_noise_rms_urad=0.5,
                                sensor_quantization_m=1e-9, sensor_delay_steps=3,
                                antenna_load_at_s=0.005),
    'bouc_wen_amplifier': {'hysteresis_model': 'bouc_wen', 'sensor_noise_rms_m': 0.0,
                           'amplifier_bandwidth_hz': 3000.0,
                           'amplifier_slew_rate_v_per_s': 2e5, 'sensor_delay_steps': 3},
    'prandtl_ishlinskii_loaded': dict(VIBRATION, hysteresis_model='prandtl_ishlinskii',
                                      creep_per_decade=0.01, antenna_load_at_s=0.0),
    'prandtl_ishlinskii_switch': {'hysteresis_model': 'prandtl_ishlinskii',
                                  'sensor_quantization_m': 2e-9, 'sensor_delay_steps': 3,
                                  'antenna_load_at_s': 0.005},
    'drive_delay_fraction': {'hysteresis_model': 'bouc_wen', 'drive_delay_s': 3.7e-5},
    'drive_delay_periods_and_fraction': dict(VIBRATION, hysteresis_model='none',
                                             drive_delay_s=2.35e-4, creep_per_decade=0.02,
                                             antenna_load_at_s=0.005),
    'drive_delay_whole_periods': {'hysteresis_model': 'prandtl_ishlinskii',
                                  'drive_delay_s': 3e-4, 'sensor_delay_steps': 2},
}
STATE = ('x', 'swing', 'hysteresis', 'lags', 'ring', 'inputs')
SIGNALS = ('theta', 'omega', 'measured', 'readings', 'disturbance', 'u_applied',
           'u_effective', 'stack_voltage') + STATE


def _inputs(rng):
    """Random commands beyond the ±5 V limit, held runs (small reversals under noise-like
    chatter), and two non-finite ones."""
    u = rng.uniform(-6.0, 6.0, (STEPS, 2))
    u[30:50] = u[30] + 0.02 * rng.standard_normal((20, 2))
    u[60, 0], u[75, 1] = np.nan, np.inf
    return u


def _snapshot(plant):
    return {name: np.array(value, copy=True) for name, value in plant.state._asdict().items()}


@pytest.mark.parametrize('name', CONFIGURATIONS)
def test_if_the_oracle_takes_each_recorded_state_then_its_next_step_is_the_compiled_one(
        name):
    worst = {}
    for seed in range(1, 11):
        config = plant_config_from_file(ROOT / 'config/plant.yaml', TS, seed=seed,
                                        overrides=CONFIGURATIONS[name])
        plant = StagePlant(config)
        expected, actual = {k: [] for k in SIGNALS}, {k: [] for k in SIGNALS}
        for u in _inputs(np.random.default_rng(seed)):
            before = _snapshot(plant)
            plant.advance(u)
            predicted = oracle.step(before, u)
            after, out = plant.state, plant.state.out[0]
            assert bool(out['loaded']) == predicted['loaded']
            for signal in SIGNALS:
                value = getattr(after, signal) if signal in STATE else out[signal]
                actual[signal].append(np.ravel(value).copy())
                expected[signal].append(np.ravel(predicted[signal]))
        for signal in SIGNALS:
            a, e = np.array(actual[signal]), np.array(expected[signal])
            scale = np.max(np.abs(a), initial=0.0)
            error = np.max(np.abs(a - e), initial=0.0)
            assert error <= 1e-9 * scale, (seed, signal, error, scale)
            worst[signal] = max(worst.get(signal, 0.0), error / scale if scale else 0.0)
    # The configuration exercised what it names (a test that cannot fail is a defect).
    assert worst['theta'] < 1e-9
    if 'vibration_noise_rms_urad' in CONFIGURATIONS[name] or 'tone' in str(
            CONFIGURATIONS[name]):
        assert np.ptp(np.array(actual['disturbance'])) > 0
    if CONFIGURATIONS[name]['hysteresis_model'] != 'none':
        assert np.ptp(np.array(actual['hysteresis'])) > 0


def test_if_the_oracle_is_wrong_then_the_comparison_sees_it():
    """The comparison is sharp: the oracle with Bd's sign flipped, or one stack's
    hysteresis state nudged by 1e-6, is caught on the first step."""
    config = plant_config_from_file(ROOT / 'config/plant.yaml', TS, seed=1,
                                    overrides={'hysteresis_model': 'bouc_wen'})
    plant = StagePlant(config)
    before = _snapshot(plant)
    plant.advance((1.0, -2.0))
    good = oracle.step(before, (1.0, -2.0))
    flipped = dict(before, bd=-before['bd'])
    nudged = dict(before, hysteresis=before['hysteresis'] + np.eye(8)[0] * 1e-6)
    assert np.max(np.abs(good['x'] - plant.state.x)) <= 1e-9 * np.max(np.abs(plant.state.x))
    for wrong in (flipped, nudged):
        assert not np.allclose(oracle.step(wrong, (1.0, -2.0))['x'], plant.state.x,
                               rtol=1e-9, atol=0)


@pytest.mark.parametrize('model', ['bouc_wen', 'prandtl_ishlinskii'])
def test_if_a_model_is_calibrated_then_its_compiled_response_is_the_oracles(model):
    """The calibration's cycle (hysteresis_response, the plant's kernel) against the
    oracle's model point by point, on a full cycle and a random walk with small reversals."""
    config = HysteresisConfig(model=model)
    parameter, gain = calibration(config, 50.0)
    hysteresis = make_hysteresis(config, 50.0)
    rng = np.random.default_rng(2)
    v = np.concatenate([np.linspace(0, 50, 300), np.linspace(50, -50, 600),
                        np.cumsum(rng.normal(0, 1.5, 900)).clip(-50, 50)])
    record, thresholds = hysteresis.kernel_settings()
    state, expected = hysteresis.initial_state(), []
    for value in v:
        h, state = oracle.hysteresis(np.full(4, value), state, thresholds, record[0])
        expected.append(h[0])
    actual = hysteresis_response(hysteresis, v)
    assert np.max(np.abs(actual - expected)) <= 1e-9 * np.max(np.abs(actual))
    assert np.ptp(actual) > 90.0 and 0 < parameter and 0.5 < gain < 1.5
