"""Trajectory shapes (Eq. 38, Eq. 39) and error metrics against closed forms."""

import math

import numpy as np
import pytest

from pos_experiment.metrics import tracking_error_stats
from pos_trajectory.errors import TrajectoryConfigError
from pos_trajectory.shapes import make_shape


def test_if_the_circle_of_eq38_is_sampled_then_it_is_600_sin_and_600_cos():
    circle = make_shape('circle', amplitude_rad=600e-6, frequency_hz=1.0)
    t = np.array([0.0, 0.125, 0.25, 0.5])
    x, y = circle.sample(t)
    np.testing.assert_allclose(x, 600e-6 * np.array([0, math.sqrt(0.5), 1, 0]), atol=1e-18)
    np.testing.assert_allclose(y, 600e-6 * np.array([1, math.sqrt(0.5), 0, -1]), atol=1e-18)


def test_if_the_ellipse_of_eq39_is_sampled_then_y_leads_by_pi_over_5():
    ellipse = make_shape('ellipse', amplitude_rad=600e-6, frequency_hz=1.0)
    x, y = ellipse.sample(np.array([0.0]))
    assert x[0] == 0.0
    assert y[0] == pytest.approx(600e-6 * math.cos(math.pi / 5))


def test_if_a_trajectory_leaves_the_stage_range_then_it_is_refused():
    with pytest.raises(TrajectoryConfigError, match='beyond the stage range'):
        make_shape('circle', amplitude_rad=1500e-6, frequency_hz=1.0)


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
