"""The safety step (pos_controller.safety), ROS-free: the predicted amplitude and the ramp
against a numpy oracle and hand computations, the detector, the shaped ramp on the simulated
stage, and the step in the ROS-free loop (the shipped experiments, the unconfigured sensor
delay, circle_pid_loaded stopping safely)."""

import functools
import math

import numpy as np
import pytest

from harness import ROOT
from pos_controller.errors import ControllerConfigError
from pos_controller.parameters import PARAMETERS
from pos_controller.safety import (CAUSE_ENVELOPE, CAUSE_EXTERNAL, CAUSE_LINK_LOSS,
                                   CAUSE_NON_FINITE, CAUSE_OSCILLATION, CAUSE_OUT_OF_RANGE,
                                   SAFETY_CAUSES, amplitude_scales, ramp_profile,
                                   safety_state, safety_state_from_values, safety_step,
                                   safety_trip, trip, zvd_shaper)
from pos_plant_sim.plant import StagePlant, plant_config_from_file
from pos_simulation.errors import ExperimentConfigError
from pos_simulation.experiment import load_experiment
from pos_simulation.simulation import run_experiment

TS = 1e-4
FN = PARAMETERS.default('safety.mode_frequency_hz')      # Eq. 27: 709.98 Hz
ENVELOPE = 1.3e-3
EXPERIMENTS = ROOT / 'config' / 'experiments'


class Oracle:
    """The safety step in numpy, written from the module's docstring, not its code."""

    def __init__(self, envelope=ENVELOPE, fn=FN, max_reading=0.01, ramp=None, detector=True,
                 window=200, windows=8, growth=3.0, floor=5e-5):
        self.envelope, self.max_reading = envelope, max_reading
        half = math.pi * fn * TS
        self.cos, self.sin = math.cos(half), math.sin(half)
        self.ramp = safety_state(TS, True).ramp if ramp is None else ramp
        self.detector, self.window, self.windows = detector, window, windows
        self.growth, self.floor = growth, floor
        self.previous = None
        self.tripped, self.cause, self.trip_step, self.j = False, 0, -1, 0
        self.u_last = np.zeros(2)
        self.step = 0
        self.values = [[], []]          # the rate term of each axis, for the windows
        self.amplitude = np.zeros(2)

    def _windows_trip(self, axis) -> bool:
        values = self.values[axis]
        if len(values) % self.window:
            return False
        peaks = np.max(np.reshape(values, (-1, self.window)), axis=1)
        rising, base = 0, 0.0
        for j in range(len(peaks)):
            last = peaks[j - 1] if j else math.inf
            if peaks[j] > last:
                base = last if rising == 0 else base
                rising += 1
            else:
                rising = 0
        return bool(rising >= self.windows and peaks[-1] >= self.floor
                    and peaks[-1] >= self.growth * base)

    def _trip(self, cause):
        if not self.tripped:
            self.tripped, self.cause, self.trip_step = True, cause, self.step
            self.u_trip = self.u_last.copy()

    def __call__(self, y, u_law):
        y = np.asarray(y, dtype=float)
        if not self.tripped:
            if not np.all(np.isfinite(y)):
                self._trip(CAUSE_NON_FINITE)
            elif np.any(np.abs(y) > self.max_reading):
                self._trip(CAUSE_OUT_OF_RANGE)
        if not self.tripped:
            previous = y if self.previous is None else self.previous
            theta = (y + previous) / (2 * self.cos)
            rate = (y - previous) / (2 * self.sin)
            self.amplitude = np.hypot(theta, rate)
            if np.any(self.amplitude > self.envelope):
                self._trip(CAUSE_ENVELOPE)
            if self.detector and self.previous is not None:
                for axis in range(2):
                    self.values[axis].append(abs(rate[axis]))
                    if self._windows_trip(axis):
                        self._trip(CAUSE_OSCILLATION)
            self.previous = y
        if self.tripped:
            self.j = min(self.j + 1, len(self.ramp) - 1)
            u = self.u_trip * self.ramp[self.j]
        else:
            u = np.asarray(u_law, dtype=float)
        self.u_last = np.where(np.isfinite(u), u, self.u_last)
        self.step += 1
        return u


def _sinusoid_pair(amplitude, phase, frequency=FN):
    w = 2 * math.pi * frequency * TS
    return amplitude * math.sin(phase - w), amplitude * math.sin(phase)


# --- the predicted amplitude: hand computations ------------------------------------------

@pytest.mark.parametrize('phase', [0.0, 0.4, 1.3, 2.9, 4.4])
def test_amplitude_of_a_sampled_sinusoid_at_the_mode_is_exact(phase):
    """Two samples of A sin(ωn t) give A at any phase: the invariant
    A² sin²(ωTs) = y1² − 2 cos(ωTs) y1 y0 + y0², computed here independently."""
    state = safety_state(TS, True, envelope_rad=1.0)
    y0, y1 = _sinusoid_pair(1e-3, phase)
    u = np.empty(2)
    safety_step(np.array([y0, y0]), np.zeros(2), state, u)
    safety_step(np.array([y1, -y1]), np.zeros(2), state, u)
    w = 2 * math.pi * FN * TS
    invariant = math.sqrt(y1 * y1 - 2 * math.cos(w) * y1 * y0 + y0 * y0) / math.sin(w)
    assert invariant == pytest.approx(1e-3, rel=1e-12)
    assert state.status[0]['amplitude'][0] == pytest.approx(1e-3, rel=1e-12)
    # y axis: (y0, -y1) is no sinusoid; the oracle's formula still holds.
    oracle = Oracle(envelope=1.0)
    oracle([y0, y0], [0, 0])
    oracle([y1, -y1], [0, 0])
    np.testing.assert_allclose(state.status[0]['amplitude'], oracle.amplitude, rtol=1e-14)


def test_amplitude_of_a_still_stage_is_its_tilt_over_cos_half_wt():
    """|y| / cos(π fn Ts): at 710 Hz and 10 kHz cos(0.22305) = 0.975226, 2.54 % above."""
    state = safety_state(TS, True, envelope_rad=1.0, mode_frequency_hz=710.0)
    u = np.empty(2)
    for _ in range(3):
        safety_step(np.array([1e-3, -5e-4]), np.zeros(2), state, u)
    assert math.cos(math.pi * 0.071) == pytest.approx(0.975226, abs=1e-6)
    np.testing.assert_allclose(state.status[0]['amplitude'],
                               [1e-3 / 0.975226, 5e-4 / 0.975226], rtol=1e-6)
    position, rate = amplitude_scales(710.0, TS)
    assert position == pytest.approx(0.5 / 0.975226, rel=1e-6)
    assert rate == pytest.approx(0.5 / math.sin(math.pi * 0.071), rel=1e-15)


def test_default_mode_is_eq27():
    """The default ωn and ζ are Eq. 27's Gxx: sqrt(1.99e7) / 2π = 709.98 Hz,
    71.38 / (2 sqrt(1.99e7)) = 0.0080."""
    assert PARAMETERS.default('safety.mode_frequency_hz') == pytest.approx(709.98, abs=0.01)
    assert PARAMETERS.default('safety.mode_damping') == pytest.approx(0.0080, abs=1e-4)
    assert PARAMETERS.default('safety.envelope_urad') == 1300.0


def test_noise_of_the_rate_term_is_small():
    """σ = 0.71 µrad white noise: the rate term's rms is σ √2 / (2 sin(π fn Ts)) =
    2.27 µrad (0.2 % of the envelope); measured over 20,000 samples within 3 %."""
    rng = np.random.default_rng(7)
    y = rng.normal(0.0, 0.71e-6, (20000, 2))
    _, rate = amplitude_scales(FN, TS)
    measured = np.std(np.diff(y, axis=0) * rate)
    expected = 0.71e-6 * math.sqrt(2) * 0.5 / math.sin(math.pi * FN * TS)
    assert expected == pytest.approx(2.27e-6, rel=0.01)
    assert measured == pytest.approx(expected, rel=0.03)


# --- the ramp: hand computations ----------------------------------------------------------

def test_zvd_shaper_known_values():
    """K = exp(−ζπ/√(1−ζ²)) = 0.975180 at ζ = 0.008; impulses 1, 2K, K² over (1 + K)²;
    half a damped period 0.5 / (710 √(1−ζ²) 1e-4) = 7.04 → 7 samples."""
    amplitudes, delays = zvd_shaper(710.0, 0.008, TS)
    k = 0.975180
    np.testing.assert_allclose(amplitudes, np.array([1, 2 * k, k * k]) / (1 + k) ** 2,
                               rtol=1e-6)
    assert amplitudes.sum() == pytest.approx(1.0, abs=1e-15)
    assert delays.tolist() == [0, 7, 14]


def test_ramp_profile_known_values_and_bounded_rate():
    """Unshaped, N = 4: (1 + cos(π j / 4)) / 2 = 1, 0.853553, 0.5, 0.146447, 0. Shaped:
    from 1 to exactly 0, never rising, each step at most π / (2 N) of the drive."""
    np.testing.assert_allclose(ramp_profile(4), [1, 0.853553, 0.5, 0.146447, 0], atol=1e-6)
    for n in (1, 10, 37):
        amplitudes, delays = zvd_shaper(FN, 0.008, TS)
        profile = ramp_profile(n, amplitudes, delays)
        assert len(profile) == n + 15 and profile[0] == 1.0 and profile[-1] == 0.0
        steps = np.diff(profile)
        assert np.all(steps <= 0)
        assert -steps.min() <= math.pi / (2 * n) * (1 + 1e-12)
    state = safety_state(TS, True)
    assert len(state.ramp) == 10 + 15         # 1 ms and two half periods: 2.4 ms


# --- the kernel against the oracle, many seeds --------------------------------------------

def _random_run(rng, steps=3000):
    """Measurements that wander and sometimes ring up at some frequency; law drives."""
    t = np.arange(steps) * TS
    frequency = rng.uniform(50, 2000)
    growth = rng.uniform(0, 120)
    start = rng.uniform(0, steps * TS)
    ring = np.where(t > start, 1e-5 * np.exp(growth * (t - start)), 0.0)
    y = (rng.normal(0, 1e-6, (steps, 2)) + rng.uniform(-6e-4, 6e-4, 2)
         + ring[:, None] * np.sin(2 * np.pi * frequency * t)[:, None] * [1, rng.uniform()])
    if rng.uniform() < 0.2:
        y[rng.integers(steps), rng.integers(2)] = rng.choice([np.nan, np.inf, 0.02])
    u = rng.uniform(-5, 5, (steps, 2))
    return y, u


@functools.lru_cache(maxsize=None)
def _oracle_run(seed):
    """The oracle over seed's random run: its drive and amplitude per step (steps, 2), the
    step it tripped at (-1: never) and its cause (kept per worker: two tests read it)."""
    y, u_law = _random_run(np.random.default_rng(seed))
    oracle = Oracle()
    u, amplitude = np.empty_like(u_law), np.empty_like(u_law)
    for k in range(len(y)):
        u[k] = oracle(y[k], u_law[k])
        amplitude[k] = oracle.amplitude
    return y, u_law, u, amplitude, oracle.trip_step, oracle.cause


@pytest.mark.parametrize('seed', range(40))
def test_kernel_equals_the_oracle_step_by_step(seed):
    """Every step's drive, predicted amplitude (until the trip) and trip flag of the kernel
    against the oracle's (the values collected per step, compared once per run)."""
    y, u_law, expected, expected_amplitude, trip_step, cause = _oracle_run(seed)
    state = safety_state(TS, True)
    steps = len(y)
    u, amplitude = np.empty((steps, 2)), np.empty((steps, 2))
    now = np.empty(steps, dtype=bool)
    step_u = np.empty(2)
    for k in range(steps):
        now[k] = safety_step(y[k], u_law[k], state, step_u)
        u[k] = step_u
        amplitude[k] = state.status[0]['amplitude']
    np.testing.assert_array_equal(np.flatnonzero(now), [trip_step] if trip_step >= 0 else [])
    # The amplitude is the oracle's until the trip, at the trip step included (the kernel
    # stops computing it after).
    until = steps if trip_step < 0 else trip_step + 1
    np.testing.assert_allclose(amplitude[:until], expected_amplitude[:until], rtol=1e-12)
    np.testing.assert_allclose(u, expected, rtol=1e-15, atol=0)
    before = steps if trip_step < 0 else trip_step
    np.testing.assert_array_equal(u[:before], u_law[:before])   # the law's drive, bit for bit
    status = state.status[0]
    assert bool(status['tripped']) == (trip_step >= 0)
    if trip_step >= 0:
        assert (status['cause'], status['trip_step']) == (cause, trip_step)


def test_some_random_runs_trip_each_way():
    """The oracle test covers every check (so it could fail on each)."""
    causes = {_oracle_run(seed)[5] for seed in range(40)}
    assert {CAUSE_ENVELOPE, CAUSE_OSCILLATION, CAUSE_NON_FINITE,
            CAUSE_OUT_OF_RANGE} <= causes


# --- trips, causes, the record -------------------------------------------------------------

def test_envelope_trip_ramps_from_the_drive_the_stage_held():
    state = safety_state(TS, True)
    u = np.empty(2)
    for k in range(10):
        assert not safety_step(np.array([1e-4 * k, 0.0]), np.array([3.0, -2.0]), state, u)
    assert u.tolist() == [3.0, -2.0]
    assert safety_step(np.array([1.4e-3, 0.0]), np.array([9.0, 9.0]), state, u)
    ramp = state.ramp
    np.testing.assert_array_equal(u, np.array([3.0, -2.0]) * ramp[1])
    for j in range(2, len(ramp) + 5):
        assert not safety_step(np.array([0.0, 0.0]), np.array([9.0, 9.0]), state, u)
        np.testing.assert_array_equal(u, np.array([3.0, -2.0]) * ramp[min(j, len(ramp) - 1)])
    assert u.tolist() == [0.0, 0.0]
    found = safety_trip(state, TS)
    assert (found.cause, found.step, found.axis, found.done) == ('tilt_envelope', 10, 0, True)
    assert found.time_s == pytest.approx(1e-3)
    assert found.value_rad > ENVELOPE
    assert found.line().startswith('tilt_envelope (axis x, ')


@pytest.mark.parametrize('reading, cause', [(math.nan, 'non_finite_reading'),
                                            (-math.inf, 'non_finite_reading'),
                                            (0.02, 'reading_out_of_range')])
def test_bad_readings_trip_with_their_cause(reading, cause):
    state = safety_state(TS, True)
    u = np.empty(2)
    safety_step(np.zeros(2), np.array([1.0, 1.0]), state, u)
    assert safety_step(np.array([0.0, reading]), np.array([1.0, 1.0]), state, u)
    found = safety_trip(state, TS)
    assert (found.cause, found.axis, found.step) == (cause, 1, 1)


def test_trip_from_outside_keeps_the_first_cause():
    state = safety_state(TS, True)
    u = np.empty(2)
    safety_step(np.zeros(2), np.array([2.0, 1.0]), state, u)
    assert trip(state, CAUSE_LINK_LOSS, 1)
    assert not trip(state, CAUSE_EXTERNAL, 2)
    safety_step(np.zeros(2), np.array([5.0, 5.0]), state, u)
    np.testing.assert_array_equal(u, np.array([2.0, 1.0]) * state.ramp[1])
    found = safety_trip(state, TS)
    assert (found.cause, found.step, found.axis) == ('link_loss', 1, -1)
    assert SAFETY_CAUSES[CAUSE_LINK_LOSS] == 'link_loss'


def test_disabled_checks_pass_everything_but_a_trip_from_outside_still_ramps():
    state = safety_state(TS, True, enabled=False)
    u = np.empty(2)
    assert not safety_step(np.array([0.05, math.nan]), np.array([4.0, 4.0]), state, u)
    assert u.tolist() == [4.0, 4.0] and safety_trip(state, TS) is None
    trip(state, CAUSE_EXTERNAL, 1)
    safety_step(np.zeros(2), np.array([4.0, 4.0]), state, u)
    assert u[0] == 4.0 * state.ramp[1] < 4.0


# --- the detector ---------------------------------------------------------------------------

def _growing(rate_per_window, windows, frequency=300.0, start=2e-5, window=200):
    steps = windows * window + 1
    t = np.arange(steps) * TS
    envelope = start * rate_per_window ** (np.arange(steps) / window)
    x = envelope * np.sin(2 * np.pi * frequency * t)
    return np.column_stack([x, np.zeros(steps)])


def test_detector_trips_on_a_growing_oscillation_when_the_hand_count_says():
    """×1.5 per 20 ms window at 300 Hz from 20 µrad: the rate term is about 300/710 of the
    tilt amplitude, so its peak at the end of window j (steps 200 j + 1 … 200 (j + 1): the
    rate needs two samples) is about 8.5 µrad · 1.5^(j+1). Window 0 is the first peak,
    windows 1 … 8 rise: at the end of window 8 (step 1800) eight rises, ×26 since window 0
    (≥ 3) and 327 µrad (≥ 50 µrad): the trip — while the tilt is 20 µrad · 1.5^9 = 769 µrad,
    inside the envelope."""
    y = _growing(1.5, 10)
    state = safety_state(TS, True)
    u = np.empty(2)
    for k in range(len(y)):
        safety_step(y[k], np.zeros(2), state, u)
    found = safety_trip(state, TS)
    assert found.cause == 'growing_oscillation' and found.axis == 0
    assert found.step == 9 * 200
    assert state.status[0]['peak_amplitude'][0] < 0.65 * ENVELOPE
    # The same signal in open loop: no detector, no trip (the envelope is not reached).
    state = safety_state(TS, False)
    for k in range(len(y)):
        safety_step(y[k], np.zeros(2), state, u)
    assert safety_trip(state, TS) is None


def test_detector_ignores_a_decaying_ring_and_slow_growth_below_the_floor():
    state = safety_state(TS, True)
    u = np.empty(2)
    for y in (_growing(0.7, 20, 710.0, 5e-4), _growing(1.5, 8, 300.0, 1e-6)):
        for k in range(len(y)):
            safety_step(y[k], np.zeros(2), state, u)
        assert safety_trip(state, TS) is None


# --- the ramp on the simulated stage --------------------------------------------------------

def _quiet_trip(plant_overrides, shaped, seed, hold=5000):
    """Hold 5 V on both axes until the ringing of the start has decayed (0.5 s, 18 time
    constants), trip from outside, then 0.2 s more: the true tilt after the trip."""
    config = plant_config_from_file(ROOT / 'config' / 'plant.yaml', TS, seed, plant_overrides)
    plant = StagePlant(config)
    state = safety_state(TS, True, shaped=shaped, enabled=False)   # the 5 V step rings
    u = np.empty(2)
    truth = []
    for k in range(hold + 2000 + len(state.ramp)):
        if k == hold:
            trip(state, CAUSE_EXTERNAL, k)
        out = plant.outputs()
        truth.append(out.theta_rad)
        safety_step(out.measured_rad, np.array([5.0, 5.0]), state, u)
        plant.advance(u)
    truth = np.array(truth)
    return truth[hold - 1], truth[hold:], truth[hold + len(state.ramp):]


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_shaped_ramp_from_full_drive_does_not_ring(seed):
    """Linear stage (no hysteresis): the drive from 5 V to 0 V by the shaped ramp leaves a
    ringing below 0.1 % of the static change and never undershoots by more; the same
    ramp unshaped (1 ms raised cosine alone, 0.7 of a period) leaves more than 40 %."""
    static, after, tail = _quiet_trip({'hysteresis_model': 'none'}, True, seed)
    assert np.all(static > 1.15e-3)
    ring = np.abs(tail).max(axis=0)
    assert np.all(ring < 1e-3 * static)
    assert np.all(after.min(axis=0) > -1e-3 * static)
    assert np.abs(after).max() <= static.max() + 5e-6
    _, _, unshaped_tail = _quiet_trip({'hysteresis_model': 'none'}, False, seed)
    assert np.all(np.abs(unshaped_tail).max(axis=0) > 0.4 * static)


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_shaped_ramp_on_the_default_stage_stays_inside_the_envelope(seed):
    """The shipped stage (Bouc-Wen hysteresis, sensor noise): inside the envelope all the
    way down, and never below zero by more than the noise (the hysteresis leaves a
    remnant tilt of the same sign)."""
    static, after, _ = _quiet_trip({}, True, seed)
    assert np.abs(after).max() < ENVELOPE
    assert after.min() > -5e-6


# --- configuration ----------------------------------------------------------------------------

def test_bad_settings_are_refused_in_one_line():
    with pytest.raises(ControllerConfigError, match="'safety.mode_frequency_hz' = 6000"):
        safety_state(TS, True, mode_frequency_hz=6000.0)
    with pytest.raises(ControllerConfigError, match="'safety.ramp_s' = 1e-05"):
        safety_state(TS, True, ramp_s=1e-5)


def test_parameter_values_build_the_defaults():
    state = safety_state_from_values(PARAMETERS.defaults(), TS, True)
    default = safety_state(TS, True)
    assert state.settings.tobytes() == default.settings.tobytes()
    assert state.ramp.tolist() == default.ramp.tolist()
    assert not safety_state_from_values(PARAMETERS.defaults(), TS, False).settings[0][
        'detector']


# --- the ROS-free loop --------------------------------------------------------------------

def _experiment(name, seed=1, controller=None, plant=None):
    config = load_experiment(EXPERIMENTS / f'{name}.yaml', {'seed': seed})
    config.nodes['controller'].parameters.update(controller or {})
    config.nodes['plant'].parameters.update(plant or {})
    return config


@pytest.mark.parametrize('name', sorted(p.stem for p in EXPERIMENTS.glob('*.yaml')
                                        if p.stem != 'circle_pid_loaded'))
def test_shipped_experiments_do_not_trip_and_are_unchanged(name):
    """The first 0.6 s (the start transients: the largest amplitudes of the runs) with the
    safety step as shipped and with it off: the same numbers bit for bit."""
    run = run_experiment(_experiment(name), duration_s=0.6)
    off = run_experiment(_experiment(name, controller={'safety.enabled': False}),
                         duration_s=0.6)
    assert run.trip is None and run.data.truth_steps == 6000
    for field in ('truth_rad', 'measured_rad', 'u_v'):
        assert getattr(run.data, field).tobytes() == getattr(off.data, field).tobytes()


def test_circle_pid_loaded_stops_safely():
    config = load_experiment(EXPERIMENTS / 'circle_pid_loaded.yaml')
    assert config.expect == 'stopped_safely'
    run = run_experiment(config)
    assert run.trip.cause == 'tilt_envelope' and run.trip.done
    steps = run.data.truth_steps
    assert steps == run.trip.step + len(run.safety.ramp) - 1
    assert run.data.u_v[-1].tolist() == [0.0, 0.0]
    # the stepped loop (as the nodes step) stops at the same step with the same numbers
    stepped = run_experiment(config, compiled=False)
    assert stepped.trip == run.trip
    assert stepped.data.truth_rad.tobytes() == run.data.truth_rad.tobytes()
    assert stepped.data.u_v.tobytes() == run.data.u_v.tobytes()


def test_expect_is_validated(tmp_path):
    text = (EXPERIMENTS / 'circle_pid.yaml').read_text()
    path = tmp_path / 'config' / 'experiments' / 'bad.yaml'
    path.parent.mkdir(parents=True)
    path.write_text(text.replace('experiment:\n', 'experiment:\n  expect: stopped\n', 1))
    with pytest.raises(ExperimentConfigError, match="expect = 'stopped': allowed completes, "
                                                    'stopped_safely'):
        load_experiment(path)
    assert load_experiment(EXPERIMENTS / 'circle_pid.yaml').expect == 'completes'


@pytest.mark.parametrize('name', ['circle_mvstc', 'circle_pid'])
@pytest.mark.parametrize('delay', [1, 2])
@pytest.mark.parametrize('seed', [1, 2, 3])
def test_unconfigured_sensor_delay_ends_safely(name, delay, seed):
    """One or two samples of sensor delay the law does not know: without the safety step
    MVSTC swings to 27 mrad and the PID grows; with it the true tilt stays below twice the
    envelope and is back inside within 0.1 s (0.2 s of 0 V watched after the ramp)."""
    run = run_experiment(_experiment(name, seed, plant={'sensor_delay_steps': delay}),
                         hold_after_ramp_s=0.2)
    assert run.trip is not None and run.trip.cause == 'tilt_envelope' and run.trip.done
    tilt = np.abs(run.data.truth_rad).max(axis=1)
    assert tilt.max() < 2 * ENVELOPE
    outside = np.nonzero(tilt > ENVELOPE)[0]
    assert len(outside) and (outside[-1] - outside[0] + 1) * TS < 0.1


def test_without_the_safety_step_the_delay_swings_far_out():
    """The case the envelope is for (so the test above can fail): MVSTC with one sample
    of unconfigured delay and the safety step off passes 20 mrad."""
    run = run_experiment(_experiment('circle_mvstc', plant={'sensor_delay_steps': 1},
                                     controller={'safety.enabled': False}), duration_s=0.2)
    assert np.abs(run.data.truth_rad).max() > 20e-3

