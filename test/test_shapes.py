"""Trajectory shapes against closed forms, scipy's chirp, and the stage's range."""

import math

import numpy as np
import pytest
from scipy import signal

from pos_trajectory.errors import TrajectoryConfigError
from pos_trajectory.parameters import PARAMETERS, shape_from_parameters

DEFAULTS = {spec.name: spec.default for spec in PARAMETERS}


def shape(**values):
    return shape_from_parameters({**DEFAULTS, **values})


def test_if_the_circle_of_eq38_is_sampled_then_it_is_600_sin_and_600_cos():
    x, y = shape(shape='circle').sample(np.array([0.0, 0.125, 0.25, 0.5]))
    np.testing.assert_allclose(x, 600e-6 * np.array([0, math.sqrt(0.5), 1, 0]), atol=1e-18)
    np.testing.assert_allclose(y, 600e-6 * np.array([1, math.sqrt(0.5), 0, -1]), atol=1e-18)


def test_if_the_ellipse_of_eq39_is_sampled_then_y_leads_by_pi_over_5():
    x, y = shape(shape='ellipse').sample(np.array([0.0, 0.3]))
    assert x[0] == 0.0
    assert y[0] == pytest.approx(600e-6 * math.cos(math.pi / 5))
    assert y[1] == pytest.approx(600e-6 * math.cos(2 * math.pi * 0.3 + math.pi / 5))


def test_if_a_step_is_sampled_then_it_jumps_at_its_time_on_its_axis_only():
    x, y = shape(shape='step', axis='y', amplitude_urad=200.0, step_time_s=0.01).sample(
        np.arange(98, 103) * 1e-4)
    np.testing.assert_array_equal(x, 0.0)
    np.testing.assert_allclose(y, [0, 0, 200e-6, 200e-6, 200e-6])


def test_if_a_staircase_is_sampled_then_each_dwell_adds_one_step_up_to_the_count():
    stairs = shape(shape='staircase', axis='both', stair_step_urad=15.0, stair_dwell_s=0.1,
                   stair_count=3)
    x, y = stairs.sample(np.array([0.0, 0.0999, 0.1, 0.25, 0.3, 0.35, 10.0]))
    np.testing.assert_allclose(x, np.array([0, 0, 15, 30, 45, 45, 45]) * 1e-6)
    np.testing.assert_allclose(y, x)
    # k Ts lands on the new stair although 1000 * 1e-4 is not exactly 0.1 in binary
    assert stairs.sample(np.array([1000 * 1e-4]))[0][0] == pytest.approx(15e-6)


def test_if_a_chirp_is_sampled_then_it_equals_scipys_logarithmic_chirp():
    t = np.arange(0, 2.0, 1e-4)
    x, y = shape(shape='chirp', axis='x', amplitude_urad=10.0, chirp_start_hz=10.0,
                 chirp_end_hz=1000.0, chirp_sweep_s=2.0, chirp_segment_s=2.5).sample(t)
    expected = 10e-6 * signal.chirp(t, 10.0, 2.0, 1000.0, method='logarithmic', phi=-90)
    np.testing.assert_allclose(x, expected, atol=1e-9 * 10e-6)
    np.testing.assert_array_equal(y, 0.0)


def test_if_a_chirp_sweeps_xy_then_y_sweeps_the_same_in_the_second_segment():
    chirp = shape(shape='chirp', axis='xy', amplitude_urad=10.0, chirp_sweep_s=1.0,
                  chirp_segment_s=1.5)
    t = np.arange(0, 3.0, 1e-3)
    x, y = chirp.sample(t)
    np.testing.assert_array_equal(x[t >= 1.0], 0.0)
    np.testing.assert_allclose(y[1500:], x[:1500], atol=1e-18)


def test_if_a_csv_is_given_then_it_is_interpolated_and_held_at_its_ends(tmp_path):
    path = tmp_path / 'path.csv'
    path.write_text('time_s,theta_x_urad,theta_y_urad\n0.0,0,10\n1.0,100,-10\n')
    x, y = shape(shape='csv', csv_file=str(path)).sample(np.array([-1.0, 0.25, 1.0, 5.0]))
    np.testing.assert_allclose(x, np.array([0, 25, 100, 100]) * 1e-6)
    np.testing.assert_allclose(y, np.array([10, 5, -10, -10]) * 1e-6)


@pytest.mark.parametrize('text, match', [
    ('t,x,y\n0,0,0\n', 'header'),
    ('time_s,theta_x_rad,theta_y_rad\n0,0,0\n0,1e-6,0\n', 'increase strictly'),
    ('time_s,theta_x_rad,theta_y_rad\n0,abc,0\n', 'row 2'),
    ('time_s,theta_x_urad,theta_y_urad\n0,0,0\n1,1500,0\n', 'beyond the stage range'),
])
def test_if_a_csv_is_bad_then_one_line_names_the_file_and_the_problem(tmp_path, text, match):
    path = tmp_path / 'bad.csv'
    path.write_text(text)
    with pytest.raises(TrajectoryConfigError, match=match) as error:
        shape(shape='csv', csv_file=str(path))
    assert '\n' not in str(error.value)


def test_if_smooth_start_is_on_then_the_circle_fades_in_without_a_jump():
    circle = shape(shape='circle', smooth_start_s=0.2)
    x, y = circle.sample(np.array([0.0, 0.1, 0.2, 0.5]))
    assert (x[0], y[0]) == (0.0, 0.0)
    assert y[1] == pytest.approx(0.5 * 600e-6 * math.cos(2 * math.pi * 0.1))
    assert y[3] == pytest.approx(-600e-6)


@pytest.mark.parametrize('values, match', [
    (dict(shape='circle', amplitude_urad=1500.0), 'peak on x = 1500.0 urad: beyond'),
    (dict(shape='staircase', axis='y', stair_step_urad=200.0, stair_count=6),
     'peak on y = 1200.0 urad: beyond the stage range of \\+/-1190'),
    (dict(shape='step', axis='xy'), "only for shape 'chirp'"),
    (dict(shape='chirp', chirp_start_hz=100.0, chirp_end_hz=10.0), 'need 0 < start < end'),
    (dict(shape='csv'), 'needs csv_file'),
])
def test_if_a_trajectory_is_invalid_or_beyond_range_then_it_is_refused(values, match):
    with pytest.raises(TrajectoryConfigError, match=match):
        shape(**values)


def test_if_the_shapes_take_sin_cos_and_pow_compiled_then_they_are_glibcs_bit_for_bit():
    # The known answer: CPython's math module, which calls glibc directly (numpy's SIMD
    # sin differs in the last bit by CPU; the compiled kernels must not).
    from pos_trajectory import shapes
    rng = np.random.default_rng(7)
    phases = np.concatenate([rng.uniform(-1e4, 1e4, 20000), rng.uniform(-4, 4, 20000),
                             2 * math.pi * 5.0 * np.arange(40000) * 1e-4])
    assert shapes.COMPILED_FROM_ELEMENTS <= 20000        # every array below: compiled
    for function in (math.sin, math.cos):
        expected = np.array([function(v) for v in phases])
        assert np.array_equal(shapes._libm(function, phases.reshape(2, -1)).reshape(-1),
                              expected)
    exponents = rng.uniform(0.0, 1.0, 20000)
    assert np.array_equal(shapes._libm_pow(100.0, exponents),
                          np.array([math.pow(100.0, v) for v in exponents]))


def test_if_the_trajectory_node_is_imported_then_numba_is_not():
    """Its chunks (1,000 samples) call glibc per element: numba's import (about a second of
    CPU at every node start) is left to the long arrays of the ROS-free loop."""
    import subprocess
    import sys
    code = ('import sys, pos_trajectory.trajectory_node; '
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('numba', 'scipy')))")
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            check=True)
    assert result.stdout.strip() == '[]'
