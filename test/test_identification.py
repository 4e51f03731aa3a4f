"""Identification of the stage from an open-loop recording (pos_analysis.identification, the
``identify`` executable) and the stage-model file (pos_stage_model.model_file).

Known answers: a noise-free chirp through the simulated stage (hysteresis off: exactly Eq. 27)
is identified to Eq. 27's own numbers; with the sensors' noise the direct paths within 1 % in
gain and natural frequency and 5 % in damping, the cross paths within 10 % and 2 %; the
intervals' coverage over 20 seeds (long)."""

import dataclasses
import math
import subprocess

import numpy as np
import pytest
from scipy.signal import lfilter

from harness import ROOT, executable
from pos_analysis.identification import IdentificationError, identify_paths
from pos_common.message_constants import SOURCE_OPEN_LOOP, SOURCE_PID
from pos_simulation.experiment import load_experiment
from pos_simulation.simulation import run_experiment
from pos_stage_model.errors import StageModelError
from pos_stage_model.model import (EQ27_PATHS_URAD, PATHS, delayed_path_coefficients,
                                   eq27_model, path_zoh_coefficients, path_zoh_delayed,
                                   split_delay)
from pos_stage_model.model_file import (PATH_FIELDS, eq27_model_file, load_model_file,
                                        write_model_file)
from recordings import write_recording

TS = 1e-4
CHIRP = ROOT / 'config' / 'experiments' / 'chirp_open_loop.yaml'
IDENTIFY = executable('pos_analysis', 'identify')


def _chirp(seed=1, **plant):
    config = load_experiment(CHIRP, {'seed': seed})
    if plant:
        from dataclasses import replace
        spec = config.nodes['plant']
        config = replace(config, nodes={**config.nodes, 'plant': replace(
            spec, parameters={**spec.parameters, **plant})})
    return run_experiment(config).data


@pytest.fixture(scope='module')
def chirp():
    return _chirp()


@pytest.fixture(scope='module')
def measured_fit(chirp):
    """The fit of the shipped chirp's measurements (seed 1)."""
    return identify_paths(chirp.u_v, chirp.measured_rad, TS)


def _true(name):
    path = EQ27_PATHS_URAD[name]
    return {'dc_gain_urad_per_v': path.dc_gain, 'natural_frequency_hz':
            path.natural_frequency_hz, 'damping_ratio': path.damping_ratio, 'delay_s': 0.0}


# -- the delayed path's coefficients ---------------------------------------------------------

@pytest.mark.parametrize('delay_s', [0.0, 0.37e-4, 1e-4, 2.35e-4])
def test_if_a_path_is_delayed_then_its_coefficients_are_the_state_space_step(delay_s):
    """The transfer function's output equals stepping x(k+1) = Ad x + b u(k−n) + b_late
    u(k−n−1) (the closed forms of path_zoh_delayed) on a random input; at no delay it is
    path_zoh_coefficients' bit for bit."""
    path = eq27_model().paths['xx']
    if delay_s == 0.0:
        b0, a0 = path_zoh_coefficients(path, TS)
        b, a = delayed_path_coefficients(path, TS, 0.0)
        assert b.tolist() == b0.tolist() and a.tolist() == a0.tolist()
    u = np.random.default_rng(3).normal(size=400)
    periods, fraction = split_delay(delay_s, TS)
    ad, now, late = (np.array(m) for m in path_zoh_delayed(path, TS, fraction))
    late_input = np.concatenate([np.zeros(periods), u])[:len(u)]
    x, previous, expected = np.zeros(2), 0.0, []
    for k in range(len(u)):
        expected.append(x[0])
        x = ad @ x + now * late_input[k] + late * previous
        previous = late_input[k]
    b, a = delayed_path_coefficients(path, TS, delay_s)
    got = lfilter(np.concatenate([[0.0], b]), a, u)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-13 * np.max(np.abs(expected)))


# -- the model file ------------------------------------------------------------------------

def test_if_a_model_file_is_written_then_it_reads_back_the_same(tmp_path):
    model = eq27_model_file()
    path = write_model_file(tmp_path / 'eq27.yaml', model)
    again = load_model_file(path)
    assert again.paths == model.paths and again.antenna_mounted is False
    continuous = again.continuous_model()
    for name in PATHS:        # Eq. 27's a0, a1, gain back through K, fn, ζ
        expected = eq27_model().paths[name]
        got = continuous.paths[name]
        for attribute in ('gain', 'a1', 'a0'):
            assert getattr(got, attribute) == pytest.approx(getattr(expected, attribute),
                                                            rel=1e-14)


@pytest.mark.parametrize('text, message', [
    ('model: {paths: {xx: {}}}', "model.paths = ['xx']: expected exactly xx, xy, yx, yy"),
    ('[1, 2]', 'expected a mapping with a top-level key model'),
    ('model: {paths: {xx: {dc_gain_urad_per_v: 1, natural_frequency_hz: 700, '
     'damping_ratio: -0.1}, xy: {}, yx: {}, yy: {}}}',
     'model.paths.xx.damping_ratio = -0.1: expected a number in [1e-5, 10]'),
    ('model: {paths: {xx: {dc_gain_urad_per_v: 1, natural_frequency_hz: 700, '
     'damping_ratio: 0.01, gain: 3}, xy: {}, yx: {}, yy: {}}}',
     'model.paths.xx.gain: unknown entry'),
    ('model: {paths: {xx: {natural_frequency_hz: 700, damping_ratio: 0.01}, xy: {}, yx: {}, '
     'yy: {}}}', 'model.paths.xx.dc_gain_urad_per_v: missing'),
    ('model: [', 'not valid YAML'),
])
def test_if_a_model_file_is_wrong_then_the_error_names_the_entry(tmp_path, text, message):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(StageModelError, match=f"model file '{path}'") as error:
        load_model_file(path)
    assert message in str(error.value) and '\n' not in str(error.value)


def test_if_the_model_file_is_missing_then_one_line_says_so(tmp_path):
    with pytest.raises(StageModelError, match='cannot read'):
        load_model_file(tmp_path / 'none.yaml')


# -- the fit -----------------------------------------------------------------------------

def test_if_the_chirp_is_noise_free_then_eq27_is_identified_exactly(chirp):
    """The true tilt (hysteresis off: the stage is Eq. 27's ZOH) fits to its own numbers."""
    estimates = identify_paths(chirp.u_v, chirp.truth_rad, TS)
    for name in PATHS:
        for key, value in _true(name).items():
            got = getattr(estimates[name], key)
            assert got == pytest.approx(value, rel=1e-9, abs=1e-12), (name, key)


def test_if_the_chirp_is_measured_then_the_paths_are_within_the_goals(chirp, measured_fit):
    """The shipped 4 s chirp with the sensors' noise (0.71 µrad rms): direct paths within 1 %
    in gain and frequency and 5 % in damping, cross paths (1.2-1.5 % coupling) within 10 %
    and 2 % (achieved over seeds 1-20: 0.06 %, 0.001 %, 0.09 %; 3.6 %, 0.04 %)."""
    estimates = measured_fit
    for name in PATHS:
        true = _true(name)
        got = estimates[name]
        direct = name[0] == name[1]
        assert got.dc_gain_urad_per_v == pytest.approx(
            true['dc_gain_urad_per_v'], rel=0.01 if direct else 0.10), name
        assert got.natural_frequency_hz == pytest.approx(
            true['natural_frequency_hz'], rel=0.01 if direct else 0.02), name
        if direct:
            assert got.damping_ratio == pytest.approx(true['damping_ratio'], rel=0.05)
        assert got.fit['samples'] == len(chirp.u_v)
        assert got.fit['residual_rms_urad'] == pytest.approx(0.71, rel=0.05)   # the noise
        for key in PATH_FIELDS:
            low, high = got.interval[key]
            assert low <= getattr(got, key) <= high


@pytest.mark.long
@pytest.mark.xfail(strict=True, reason=(
    'not met yet (seeds 1-20 at 8da024c): coverage 17/20 for Gxx gain (its spread is 1.16 x '
    'the standard error), and calibrated 95 % intervals sit near 1.96 x the spread: '
    'half-widths 1.64-2.29 x it'))
def test_if_20_seeds_are_identified_then_the_intervals_cover_the_truth():
    """Each 95 % interval holds the true value in at least 18 of 20 seeds, and its median
    half-width is at most twice the spread (standard deviation) of the estimates."""
    runs = [identify_paths(d.u_v, d.measured_rad, TS)
            for d in (_chirp(seed) for seed in range(1, 21))]
    for name in PATHS:
        keys = PATH_FIELDS[:3] if name[0] == name[1] else PATH_FIELDS[:2]
        for key in keys:
            true = _true(name)[key]
            values = np.array([getattr(run[name], key) for run in runs])
            intervals = np.array([run[name].interval[key] for run in runs])
            covered = np.sum((intervals[:, 0] <= true) & (true <= intervals[:, 1]))
            half = np.median(np.diff(intervals, axis=1))
            assert covered >= 18, (name, key, covered)
            assert half / 2 <= 2 * np.std(values), (name, key, half / 2, np.std(values))


# -- what identification refuses ---------------------------------------------------------

def test_if_an_input_has_no_drive_then_its_paths_are_named(chirp):
    u = chirp.u_v.copy()
    u[:, 1] = 0.0
    with pytest.raises(IdentificationError, match='paths xy and yy: no drive on u_y'):
        identify_paths(u, chirp.measured_rad, TS)


def test_if_both_inputs_are_driven_at_once_then_it_says_they_cannot_be_separated():
    u = np.random.default_rng(1).normal(0, 0.01, (20000, 2))
    with pytest.raises(IdentificationError, match='both inputs are excited at once'):
        identify_paths(u, np.zeros((20000, 2)), TS)


def test_if_the_sweep_stops_below_the_resonance_then_the_path_and_band_are_named():
    """A sweep to 300 Hz: the 710 Hz mode is outside what it excites."""
    t = np.arange(20000) * TS
    u = np.zeros((40000, 2))
    sweep = 0.04 * np.sin(2 * math.pi * (10 * t + 0.5 * (290 / 2.0) * t**2))
    u[:20000, 0], u[20000:, 1] = sweep, sweep
    y = np.column_stack([lfilter(*_eq27('xx'), u[:, 0]) + lfilter(*_eq27('xy'), u[:, 1]),
                         lfilter(*_eq27('yx'), u[:, 0]) + lfilter(*_eq27('yy'), u[:, 1])])
    with pytest.raises(IdentificationError, match='path xx: its response still rises at the top'):
        identify_paths(u, y, TS)


def _eq27(name):
    b, a = path_zoh_coefficients(eq27_model().paths[name], TS)
    return np.concatenate([[0.0], b]), a


# -- the executable on recordings ----------------------------------------------------------

def _recorded(tmp_path, data, source=SOURCE_OPEN_LOOP, steps=None):
    steps = len(data.u_v) if steps is None else steps
    return write_recording(tmp_path / 'bag', data.truth_rad[:steps], data.measured_rad[:steps],
                           data.u_v[:steps], source=source,
                           experiment={'experiment.yaml': 'experiment: {name: chirp_open_loop, '
                                       'sample_period_s: 1.0e-4}'})


def _identify(bag, output, *options):
    return subprocess.run([str(IDENTIFY), str(bag), '--output', str(output), *options],
                          capture_output=True, text=True)


def test_if_identify_reads_a_recording_then_the_model_file_is_the_fit_of_its_arrays(
        tmp_path, chirp, measured_fit):
    bag = _recorded(tmp_path, chirp)
    output = tmp_path / 'model.yaml'
    result = _identify(bag, output)
    assert result.returncode == 0, result.stderr
    model = load_model_file(output)
    # The same fit in another process: equal but for the last bits BLAS's thread count may
    # change (this process may have pinned it to one thread, the executable has not).
    for name in PATHS:
        written, fitted = model.paths[name], measured_fit[name]
        for field in dataclasses.fields(fitted):
            a, b = getattr(written, field.name), getattr(fitted, field.name)
            if isinstance(b, dict):
                assert a.keys() == b.keys()
                for key in b:
                    assert np.ravel(a[key]) == pytest.approx(np.ravel(b[key]), rel=1e-9,
                                                             abs=1e-15)
            else:
                assert a == pytest.approx(b, rel=1e-9, abs=1e-15)
    assert model.source['experiment'] == 'chirp_open_loop' and len(model.source['sha256']) == 64
    assert [line.split()[0] for line in result.stdout.splitlines()[:4]] == [
        'Gxx', 'Gxy', 'Gyx', 'Gyy']


@pytest.mark.long
def test_if_identify_draws_plots_then_bode_and_residuals_are_written(tmp_path, chirp):
    result = _identify(_recorded(tmp_path, chirp), tmp_path / 'model.yaml', '--plots',
                       str(tmp_path / 'plots'))
    assert result.returncode == 0, result.stderr
    assert (tmp_path / 'plots' / 'bode.png').stat().st_size > 10_000
    assert (tmp_path / 'plots' / 'residuals.png').stat().st_size > 10_000


@pytest.mark.parametrize('case, message', [
    ('closed', 'a closed-loop recording (drive from the PID law'),
    ('short', 'too short'),
    ('missing', 'no such recording'),
])
def test_if_the_recording_cannot_identify_the_stage_then_identify_exits_2_in_one_line(
        tmp_path, chirp, case, message):
    if case == 'missing':
        bag = tmp_path / 'none'
    else:
        bag = _recorded(tmp_path, chirp, source=SOURCE_PID if case == 'closed' else
                        SOURCE_OPEN_LOOP, steps=1000)
    output = tmp_path / 'model.yaml'
    result = _identify(bag, output)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('identify: ') and message in lines[0], \
        result.stderr
    assert not output.exists()



@pytest.mark.long
@pytest.mark.parametrize('model', ['bouc_wen', 'prandtl_ishlinskii'])
def test_if_the_stage_has_hysteresis_then_the_gain_is_its_small_signal_slope(model):
    """The shipped chirp (42 mV: inside Bouc-Wen's dead band and under the smallest play
    threshold) sees the stacks' small-signal slope, g (1 − α) for Bouc-Wen and g for
    Prandtl-Ishlinskii (0.77 and 0.75 of Eq. 27, test_hysteresis.py): the direct paths'
    gains within 3 % of it (achieved 0.2 % and 0.4 %), frequency and damping as without."""
    from pos_plant_sim.hysteresis import HysteresisConfig, make_hysteresis
    hysteresis = make_hysteresis(HysteresisConfig(model=model), 50.0)
    slope = hysteresis.gain * (1 - hysteresis.alpha) if model == 'bouc_wen' \
        else hysteresis.gain
    data = _chirp(hysteresis_model=model)
    estimates = identify_paths(data.u_v, data.measured_rad, TS)
    for name in ('xx', 'yy'):
        true = _true(name)
        got = estimates[name]
        assert got.dc_gain_urad_per_v / true['dc_gain_urad_per_v'] == pytest.approx(
            slope, rel=0.03), name
        assert got.natural_frequency_hz == pytest.approx(true['natural_frequency_hz'],
                                                         rel=0.01)
        assert got.damping_ratio == pytest.approx(true['damping_ratio'], rel=0.05)
