"""The plant beyond Eq. 27: sensors, loaded antenna, disturbances, creep, amplifier, seeds;
its step in a loop without the GIL."""

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from numba import njit, types
from scipy import signal
from scipy.integrate import quad

from pos_analysis.metrics import frequency_responses
from pos_plant_sim.disturbance import DisturbanceConfig
from pos_plant_sim.drive import CreepConfig, DriveConfig
from pos_plant_sim.kernels import plant_advance
from pos_plant_sim.plant import plant_config_from_file
from pos_plant_sim.plant import AntennaConfig, PlantConfig, SensorConfig, StagePlant

from pos_stage_model.model import EQ27_PATHS_URAD
from pos_stage_model.units import URAD
from pos_trajectory.shapes import Chirp

TS = 1e-4
CONFIG = Path(__file__).resolve().parents[1] / 'config'


def _chirp_input(start_hz, end_hz, sweep_s, segment_s, amplitude_v):
    chirp = Chirp('x', amplitude_v, start_hz, end_hz, sweep_s, segment_s)
    u = np.zeros((int(round(segment_s / TS)), 2))
    u[:, 0] = chirp.sample(np.arange(len(u)) * TS)[0]
    return u


def test_if_hysteresis_and_imperfections_are_off_then_the_plant_is_exactly_eq27():
    """The shipped plant file with hysteresis and noise off: each output is the sum of its
    two Eq. 27 paths, every path discretised (ZOH) and simulated by scipy.signal, not by the
    suite's own discretisation."""
    config = plant_config_from_file(CONFIG / 'plant.yaml', TS, seed=3, overrides={
        'hysteresis_model': 'none', 'sensor_noise_rms_m': 0.0, 'sensor_quantization_m': 0.0})
    u = np.random.default_rng(0).uniform(-4, 4, size=(500, 2))
    theta = StagePlant(config).simulate(u)
    expected = np.zeros_like(theta)
    for out, axis_out in enumerate('xy'):
        for inp, axis_in in enumerate('xy'):
            path = EQ27_PATHS_URAD[axis_out + axis_in]
            a, b, c, d, _ = signal.cont2discrete(
                (np.array([[0.0, 1.0], [-path.a0, -path.a1]]),
                 np.array([[0.0], [path.gain * URAD]]), np.array([[1.0, 0.0]]),
                 np.zeros((1, 1))), TS, method='zoh')
            _, y, _ = signal.dlsim((a, b, c, d, TS), u[:, inp])
            expected[:, out] += y.ravel()
    assert np.max(np.abs(theta - expected)) <= 1e-10 * np.max(np.abs(expected))


def test_if_sensors_are_noisy_then_the_tilt_noise_is_root2_sigma_over_baseline():
    sensor = SensorConfig(baseline_m=0.03, noise_rms_m=15e-9)
    plant = StagePlant(PlantConfig(sensor=sensor, seed=11))
    measured = plant.simulate(np.zeros((20000, 2)), measured=True)
    expected = math.sqrt(2) * 15e-9 / 0.03                      # 0.707 urad
    assert sensor.tilt_noise_rms_rad == pytest.approx(expected)
    for axis in range(2):
        assert np.std(measured[:, axis]) == pytest.approx(expected, rel=0.05)


def test_if_readings_are_quantised_then_they_are_multiples_of_the_resolution():
    plant = StagePlant(PlantConfig(sensor=SensorConfig(quantization_m=1e-8)))
    plant.simulate(np.tile([1.0, -0.5], (50, 1)))
    readings = plant.outputs().sensor_readings_m
    np.testing.assert_allclose(readings / 1e-8, np.round(readings / 1e-8), atol=1e-6)


def test_if_the_sensor_is_delayed_then_the_measurement_is_the_truth_of_steps_ago():
    delayed = StagePlant(PlantConfig(sensor=SensorConfig(delay_steps=2)))
    u = np.tile([2.0, 1.0], (40, 1))
    truth, measured = [], []
    for row in u:
        truth.append(delayed.outputs().theta_rad)
        measured.append(delayed.outputs().measured_rad)
        delayed.advance(row)
    truth, measured = np.array(truth), np.array(measured)
    np.testing.assert_allclose(measured[2:], truth[:-2], rtol=1e-12, atol=1e-18)
    np.testing.assert_array_equal(measured[:2], 0.0)


def test_if_the_antenna_is_mounted_then_the_tilt_resonance_found_by_a_chirp_is_87_hz():
    plant = StagePlant(PlantConfig(antenna=AntennaConfig(load_at_s=0.0)))
    u = _chirp_input(20.0, 300.0, 2.0, 4.0, 0.02)
    theta = plant.simulate(u)
    response = frequency_responses(u, theta, TS, (20.0, 300.0))['xx']
    peak_hz = response.frequency_hz[np.argmax(np.abs(response.response))]
    assert peak_hz == pytest.approx(87.0, abs=3.0)
    # DC gain and damping are kept: at 20 Hz, |G| = K / |1 - r^2 + 2j zeta r|, r = f / 87 Hz.
    r = response.frequency_hz[0] / 87.0
    expected = 240.6e-6 / abs(1 - r**2 + 2j * 0.008 * r)
    assert abs(response.response[0]) == pytest.approx(expected, rel=0.01)


def test_if_the_load_switches_mid_run_then_tilt_and_rate_are_continuous():
    plant = StagePlant(PlantConfig(antenna=AntennaConfig(load_at_s=0.01)))
    u = np.tile([1.0, -1.0], (99, 1))
    plant.simulate(u)
    before = plant.outputs()
    assert not before.antenna_loaded
    x_before = plant.state.x.copy()
    plant.advance([1.0, -1.0])
    after = plant.outputs()
    assert after.antenna_loaded
    # One step of either model from the same state: the state itself does not jump.
    unloaded_step = plant.unloaded_model.ad @ x_before + plant.unloaded_model.bd @ [1.0, -1.0]
    np.testing.assert_allclose(plant.state.x, unloaded_step, rtol=1e-12)
    # Tilt and rate at the switch are those the unloaded dynamics reached (same C: the
    # state is each path's tilt and rate) ...
    unloaded = plant.unloaded_model
    np.testing.assert_allclose(after.theta_rad, unloaded.c @ unloaded_step, rtol=1e-12)
    np.testing.assert_allclose(after.omega_rad_s, unloaded.c_rate @ unloaded_step, rtol=1e-12)
    # ... and from there on the loaded dynamics act.
    plant.advance([1.0, -1.0])
    loaded = plant.loaded_model
    np.testing.assert_allclose(plant.state.x, loaded.ad @ unloaded_step + loaded.bd @ [1.0, -1.0],
                               rtol=1e-12)


def test_if_the_base_vibrates_then_the_tones_and_the_noise_have_their_amplitudes():
    tones = DisturbanceConfig(tone_frequencies_hz=(50.0, 120.0),
                              tone_amplitudes_x_rad=(2e-6, 0.0),
                              tone_amplitudes_y_rad=(0.0, 1e-6),
                              noise_rms_rad=0.5e-6, noise_band_hz=(5.0, 200.0))
    # The stage at rest (u = 0): the true tilt is the disturbance alone.
    d = StagePlant(PlantConfig(disturbance=tones, seed=5)).simulate(np.zeros((40001, 2)))[1:]
    tones_only = StagePlant(PlantConfig(disturbance=replace(tones, noise_rms_rad=0.0), seed=5))
    pure = tones_only.simulate(np.zeros((40001, 2)))[1:]
    assert np.sqrt(np.mean(pure[:, 0]**2)) == pytest.approx(2e-6 / math.sqrt(2), rel=1e-3)
    assert np.sqrt(np.mean(pure[:, 1]**2)) == pytest.approx(1e-6 / math.sqrt(2), rel=1e-3)
    noise = d - pure
    assert np.std(noise[:, 0]) == pytest.approx(0.5e-6, rel=0.1)
    frequency, power = signal.welch(noise[:, 0], fs=1 / TS, nperseg=4096)
    in_band = (frequency > 10) & (frequency < 150)
    assert np.mean(power[frequency > 1000]) < 1e-3 * np.mean(power[in_band])


def test_if_the_seed_is_the_same_then_the_run_is_the_same_bit_for_bit():
    def run(seed):
        config = plant_config_from_file(CONFIG / 'plant.yaml', TS, seed, overrides={
            'vibration_noise_rms_urad': 0.3})
        plant = StagePlant(config)
        u = 0.5 * np.sin(np.arange(3000)[:, None] * [0.01, 0.013])
        return plant.simulate(u, measured=True)
    first, again, other = run(42), run(42), run(43)
    assert np.array_equal(first, again)
    assert not np.array_equal(first, other)


def _effective_input(drive, u_v, steps):
    """u_eff of axis x [V] over each of ``steps`` steps of command ``u_v``."""
    plant = StagePlant(PlantConfig(sample_period_s=TS, drive=drive))
    out, record = np.empty(steps), plant.state.out[0]
    for k in range(steps):
        plant.advance(u_v)
        out[k] = record['u_effective'][0]
    return out


def _creep_step(min_time_s, max_time_s, duration_s):
    return _effective_input(DriveConfig(creep=CreepConfig(0.02, min_time_s, max_time_s)),
                            (1.0, 0.0), int(round(duration_s / TS)))


def _creep_law(t_s, min_time_s, max_time_s, per_decade=0.02):
    """The continuous creep law the lags discretise: per_decade ∫ (1 − e^{−t/τ}) d log10 τ
    over [min, max] (scipy.integrate.quad)."""
    return per_decade * quad(lambda log_tau: 1.0 - math.exp(-t_s / 10.0**log_tau),
                             math.log10(min_time_s), math.log10(max_time_s), limit=200)[0]


def test_if_creep_is_on_then_a_step_settles_at_the_documented_final_value():
    """Δh (1 + per_decade · log10(max/min)): 1.04 for two decades at 2 % (30 τ_max later)."""
    out = _creep_step(1e-3, 0.1, 3.0)
    assert out[0] == 1.0                                       # instantaneous gain: Eq. 27's
    assert out[-1] == pytest.approx(1.0 + 0.02 * 2.0, rel=1e-12)


def test_if_creep_is_on_then_the_drift_follows_the_logarithmic_law_per_decade():
    """Within the range the lags' drift equals the continuous law to 0.1 % (2 lags per
    decade), and one decade of time adds per_decade (the law's 0.4 % curvature aside)."""
    out = _creep_step(0.01, 100.0, 3.0)
    drift = {t: out[int(round(t / TS))] - 1.0 for t in (0.1, 0.3, 1.0, 2.9)}
    for t, value in drift.items():
        assert value == pytest.approx(_creep_law(t, 0.01, 100.0), rel=1e-3), t
    assert drift[1.0] - drift[0.1] == pytest.approx(0.02, rel=0.005)


def test_if_the_amplifier_has_a_bandwidth_then_a_step_rises_as_a_first_order_lag():
    out = _effective_input(DriveConfig(amplifier_bandwidth_hz=1000.0), (1.0, 0.0), 20)
    k = np.arange(1, 21)
    np.testing.assert_allclose(out, 1 - np.exp(-2 * np.pi * 1000.0 * TS * k), rtol=1e-12)


def test_if_the_amplifier_slews_then_the_swing_ramps_at_the_limit():
    out = _effective_input(DriveConfig(amplifier_slew_rate_v_per_s=1e5), (4.0, 0.0), 6)
    np.testing.assert_allclose(out, [1.0, 2.0, 3.0, 4.0, 4.0, 4.0])


_HOLDS_GIL = types.ExternalFunction('PyGILState_Check', types.intc())
"""CPython's own answer to "does this thread hold the GIL?" (1 or 0), callable in a kernel."""


@njit(cache=True, nogil=True)
def _steps_without_gil(u, plant):
    """Steps the plant inside a nogil kernel; how many steps the GIL was held at."""
    held = 0
    for k in range(u.shape[0]):
        plant_advance(u[k, 0], u[k, 1], plant)
        held += _HOLDS_GIL()
    return held


@njit(cache=True)
def _holds_gil():
    return _HOLDS_GIL()


def test_if_a_compiled_loop_steps_the_plant_then_it_holds_no_gil_and_gives_the_same_numbers():
    """plant_advance takes no Python object, so a nogil loop runs it with the GIL released
    (CPython's PyGILState_Check, called inside the loop, says so at every step), and the numbers are
    those of stepping the plant from Python."""
    config = plant_config_from_file(CONFIG / 'plant.yaml', TS, seed=2,
                                    overrides={'vibration_noise_rms_urad': 0.3})
    u = np.random.default_rng(1).uniform(-5.0, 5.0, (500, 2))
    loop, stepped = StagePlant(config), StagePlant(config)
    assert _holds_gil() == 1                  # the check itself: a kernel with the GIL
    loop.reserve(len(u))
    assert _steps_without_gil(u, loop.state) == 0
    for command in u:
        stepped.advance(command)
    assert np.array_equal(loop.state.x, stepped.state.x)
    assert np.array_equal(loop.outputs().measured_rad, stepped.outputs().measured_rad)
