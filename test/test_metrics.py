"""Metrics from recorded signals, against closed forms and an independent discretisation."""

import math
import warnings

import numpy as np
import pytest
from scipy import signal

from pos_analysis.metrics import (compare_with_eq27, frequency_responses, on_target_time,
                                    staircase, step_responses, tracking_error_stats)
from pos_plant_sim.plant import PlantConfig, StagePlant
from pos_stage_model.model import EQ27_PATHS_URAD
from pos_trajectory.shapes import Chirp

TS = 1e-4


def test_if_errors_are_known_then_max_and_rms_match_hand_values():
    steps = np.arange(10)
    truth = np.zeros((10, 2))
    reference = np.zeros((10, 2))
    truth[:, 0] = np.array([0, 0, 3, -4, 0, 0, 0, 0, 0, 100]) * 1e-6
    truth[:, 1] = 2e-6
    stats = tracking_error_stats(steps, truth, reference, 0.1, (0.2, 0.8))
    # window t in [0.2, 0.8] -> steps 2..8: x errors 3, -4, 0, 0, 0, 0, 0 urad
    assert stats['x'].samples == 7
    assert stats['x'].max_abs_urad == pytest.approx(4.0)
    assert stats['x'].rms_urad == pytest.approx(math.sqrt(25 / 7))
    assert stats['y'].rms_urad == pytest.approx(2.0)


def _step_record(response, amplitude=200e-6, start=100):
    n = len(response) + start
    reference = np.zeros((n, 2))
    reference[start:, 0] = amplitude
    truth = np.zeros((n, 2))
    truth[start:, 0] = amplitude * response
    truth[start:, 1] = 3e-6 * np.sin(np.arange(len(response)) * 0.01)   # cross-axis wobble
    return reference, truth


def test_if_a_step_response_is_first_order_then_settling_is_tau_ln_33_and_no_overshoot():
    tau = 2e-3
    t = np.arange(2000) * TS
    reference, truth = _step_record(1 - np.exp(-t / tau))
    (step,) = step_responses(reference, truth, TS)
    assert step.axis == 'x' and step.amplitude_urad == pytest.approx(200.0)
    assert step.time_s == pytest.approx(100 * TS)
    # |e| = A e^{-t/tau} <= 0.03 A  <=>  t >= tau ln(1/0.03), to the next sample
    assert step.settling_time_s == pytest.approx(tau * math.log(1 / 0.03), abs=TS)
    assert step.overshoot_percent == 0.0
    assert step.cross_axis_peak_urad == pytest.approx(3.0, rel=1e-3)


def test_if_a_step_response_is_underdamped_then_overshoot_is_the_closed_form():
    zeta, wn = 0.3, 2 * math.pi * 200
    t = np.arange(4000) * TS
    _, y = signal.step(([wn**2], [1, 2 * zeta * wn, wn**2]), T=t)
    reference, truth = _step_record(y)
    (step,) = step_responses(reference, truth, TS)
    expected = 100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))   # 37.2 %
    assert step.overshoot_percent == pytest.approx(expected, rel=1e-3)


def test_if_a_transition_returns_to_its_start_level_then_its_relative_metrics_are_undefined():
    """A pulse (0 -> 50 urad -> 0 in two samples) is a transition of size 0: settling band
    and overshoot are relative to the size, so they have no value (NaN, as the metrics give
    for what they cannot define) and the summary says why instead of printing nan; the
    absolute ones are computed. No ZeroDivisionError."""
    from pos_analysis.summary import RunSummary, format_summary
    n = 400
    reference = np.zeros((n, 2))
    reference[100, 0] = 50e-6
    truth = np.zeros((n, 2))
    truth[101:, 0] = 30e-6 * np.exp(-np.arange(n - 101) / 20.0)   # the stage's reply decays
    truth[:, 1] = 1e-6
    with warnings.catch_warnings():
        warnings.simplefilter('error')             # no 0/0 behind the scenes either
        (step,) = step_responses(reference, truth, TS)
    assert step.axis == 'x' and step.amplitude_urad == 0.0 and step.time_s == 100 * TS
    assert math.isnan(step.settling_time_s) and math.isnan(step.overshoot_percent)
    # |e| <= 2 urad from 30 e^{-i/20} <= 2, i >= 20 ln 15 = 54.2: from index 1 + 55 = 56
    # on (sample 100 is index 0), for 50 samples (5 ms): raised at index 105
    assert step.on_target_time_s == pytest.approx(105 * TS)
    assert step.cross_axis_peak_urad == pytest.approx(1.0)
    summary = RunSummary('bag', n, TS, (0.0, n * TS), {}, {}, step_metrics=[step])
    (line,) = [line for line in format_summary(summary).splitlines()
               if line.startswith('step x')]
    assert 'back to its start level' in line and 'nan' not in line, line
    assert 'on target 10.50 ms' in line


def test_if_the_error_dwells_in_tolerance_then_on_target_rises_after_the_dwell():
    error = np.array([5, 3, 1, 1, 3, 1, 1, 1, 1, 0.5]) * 1e-6
    # in tolerance (2 urad) from index 5 on; a dwell of 3 samples completes at index 7
    assert on_target_time(error, 1e-3, 2e-6, 3e-3) == pytest.approx(7e-3)
    assert math.isnan(on_target_time(error, 1e-3, 0.1e-6, 3e-3))


def test_if_stairs_are_clean_then_they_are_resolved_and_if_blurred_they_are_not():
    rng = np.random.default_rng(1)
    levels = np.repeat(np.arange(6) * 15e-6, 500)
    reference = np.column_stack([levels, np.zeros_like(levels)])
    clean = reference + rng.normal(0, 1e-6, reference.shape)
    (x,) = staircase(reference, clean)
    assert x.axis == 'x' and x.step_urad == pytest.approx(15.0)
    assert len(x.stairs) == 6 and x.resolved
    assert x.stairs[3].rise_urad == pytest.approx(15.0, abs=0.5)
    blurred = reference + rng.normal(0, 8e-6, reference.shape)        # std > half a step
    assert not staircase(reference, blurred)[0].resolved
    short = reference.copy()
    short[:, 0] = reference[:, 0] * 0.5                               # only 7.5 urad per stair
    assert not staircase(reference, short)[0].resolved


def test_if_the_unloaded_stage_is_swept_then_the_estimate_is_eq27_at_every_bin():
    """10 Hz - 1 kHz log chirp on x then y, through the linear plant (no noise, no
    hysteresis); model by scipy's ZOH. The response has decayed by the end of each segment, so
    the DFT ratio is exact at the bins: within 1e-4 dB and 1e-3 deg (achieved: 1e-6 dB),
    resonance included."""
    chirp = Chirp('xy', 1.0, 10.0, 1000.0, 2.0, 2.5)
    t = np.arange(int(5.0 / TS)) * TS
    u = np.column_stack(chirp.sample(t)) * 0.02                 # 20 mV: well inside range
    config = PlantConfig(sample_period_s=TS)
    assert config.drive.hysteresis.model == 'none' and config.sensor.noise_rms_m == 0.0
    theta = StagePlant(config).simulate(u)
    estimates = frequency_responses(u, theta, TS, (10.0, 1000.0))
    assert sorted(estimates) == ['xx', 'xy', 'yx', 'yy']
    for name, estimate in estimates.items():
        path = EQ27_PATHS_URAD[name]
        num_d, den_d, _ = signal.cont2discrete(([path.gain * 1e-6], [1, path.a1, path.a0]),
                                               TS, method='zoh')
        _, model = signal.freqz(num_d.ravel(), den_d, worN=estimate.frequency_hz, fs=1 / TS)
        ratio = estimate.response / model
        assert np.max(np.abs(20 * np.log10(np.abs(ratio)))) < 1e-4, name
        assert np.max(np.abs(np.degrees(np.angle(ratio)))) < 1e-3, name
        assert estimate.frequency_hz.min() < 11 and estimate.frequency_hz.max() > 990
        # the suite's own comparison agrees
        db, deg = compare_with_eq27(estimate, TS)
        assert db < 1e-4 and deg < 1e-3


@pytest.mark.parametrize('window, expected', [((1.0, 4.0), (1.0, 2.0)),
                                              ((0.5, 1.5), (0.5, 1.5)),
                                              ((3.0, 4.0), (0.5, 2.0)),
                                              ((1.0, 2.0), (1.0, 2.0))])
def test_if_the_window_reaches_past_the_run_then_the_summary_says_the_window_computed(
        window, expected):
    """A 2 s run (steps 0 .. 19999 at 0.1 ms) ends at 2 s, its nominal length, not at its
    last sample's 1.9999 s: its window reads [1, 2] s (the samples in it are the same)."""
    from pos_analysis.summary import RunData, format_summary, summarize
    steps = np.arange(20000)
    ramp = np.stack([steps * 1e-9, -steps * 1e-9], axis=1)       # error = 1e-9 rad per step
    data = RunData('bag', steps, ramp, ramp, np.zeros_like(ramp), np.zeros_like(ramp), 1e-4,
                   {}, truth_steps=20000)
    summary = summarize(data, window)
    assert summary.window_s == expected
    last_step = min(round(expected[1] / 1e-4), 19999)
    assert summary.errors['x'].max_abs_urad == pytest.approx(last_step * 1e-3)
    assert summary.errors['x'].samples == last_step - round(expected[0] / 1e-4) + 1
    assert f't in [{expected[0]:g}, {expected[1]:g}] s' in format_summary(summary)
