"""The guard's hand-over (pos_controller.fallback): the closed-loop radius against the roots
of the characteristic polynomial, the schedule's definition, the record fit and the delay
diagnosis on data with a known model."""

import numpy as np
import pytest
from numpy.polynomial import polynomial as P

from harness import ROOT
from pos_common.param_spec import params_file_values
from pos_controller.fallback import (GAIN_MARGIN, closed_loop_radius, likely_measurement_delay,
                                     record_model, record_radius, schedule_pid)
from pos_controller.parameters import PARAMETERS
from pos_controller.pid import PidGains
from pos_stage_model.carma import fit_initial_model

TS = 1e-4


def shipped_gains():
    values = params_file_values([ROOT / 'config/controller_pid.yaml'], 'controller', PARAMETERS)
    return tuple(PidGains.from_values(values, axis) for axis in 'xy')


def _siso_radius(a1, a2, b0, b1, gains: PidGains) -> float:
    """Roots of (1 − a1 w − a2 w²)(1 − w)(1 − α w) + w (b0 + b1 w) N(w), w = z⁻¹, with the
    PID's numerator N (derivative on the measurement: the loop is the same)."""
    alpha = gains.derivative_filter_s / (gains.derivative_filter_s + TS)
    difference, lag = [1.0, -1.0], [1.0, -alpha]
    numerator = P.polyadd(P.polyadd(gains.kp_v_per_rad * P.polymul(difference, lag),
                                    gains.ki_v_per_rad_s * TS * np.array(lag)),
                          gains.kd_v_s_per_rad * (1 - alpha) / TS
                          * P.polymul(difference, difference))
    plant_den = [1.0, -a1, -a2]
    characteristic = P.polyadd(P.polymul(P.polymul(difference, lag), plant_den),
                               P.polymul(numerator, [0.0, b0 * 1e-6, b1 * 1e-6]))
    return float(np.max(1 / np.abs(P.polyroots(characteristic))))


@pytest.mark.parametrize('loaded', [None, 87.0], ids=['unloaded', 'loaded'])
@pytest.mark.parametrize('scale', [1.0, 1 / 64, 1 / 1024])
def test_if_the_model_is_decoupled_then_the_radius_is_the_scalar_loops_largest_root(loaded,
                                                                                   scale):
    theta = fit_initial_model(TS, 0, loaded)
    theta[[1, 3, 5, 7], 0] = 0.0          # no coupling: each axis its own scalar loop
    theta[[0, 2, 4, 6], 1] = 0.0
    gains = tuple(PidGains(g.kp_v_per_rad * scale, g.ki_v_per_rad_s * scale,
                           g.kd_v_s_per_rad * scale, g.derivative_filter_s)
                  for g in shipped_gains())
    expected = max(_siso_radius(theta[0, 0], theta[2, 0], theta[4, 0], theta[6, 0], gains[0]),
                   _siso_radius(theta[1, 1], theta[3, 1], theta[5, 1], theta[7, 1], gains[1]))
    assert closed_loop_radius(theta, 0, gains, TS) == pytest.approx(expected, abs=1e-9)


def test_if_the_antenna_is_mounted_then_the_schedule_is_the_largest_halving_with_the_margin():
    """Unloaded: the shipped gains are stable but not with 12 dB to spare, so half of them;
    loaded: 2^-12. Each time the next larger scale fails the margin."""
    gains = shipped_gains()

    def scaled(s):
        return tuple(PidGains(g.kp_v_per_rad * s, g.ki_v_per_rad_s * s, g.kd_v_s_per_rad * s,
                              g.derivative_filter_s) for g in gains)
    for loaded, expected_scale in ((None, 0.5), (87.0, 2.0 ** -12)):
        theta = fit_initial_model(TS, 0, loaded)

        def radius(g, theta=theta):
            return closed_loop_radius(theta, 0, g, TS)
        scheduled = schedule_pid(radius, gains)
        assert scheduled.scale == expected_scale
        assert radius(scaled(expected_scale * GAIN_MARGIN)) < 1.0
        assert radius(scaled(2 * expected_scale * GAIN_MARGIN)) >= 1.0
        assert scheduled.pole_radius == pytest.approx(radius(scaled(expected_scale)))


def test_if_no_model_is_finite_or_no_gain_is_stable_then_there_is_no_schedule():
    gains = shipped_gains()
    assert schedule_pid(lambda g: float('nan'), gains) is None
    assert schedule_pid(lambda g: 1.5, gains) is None


@pytest.mark.parametrize('delay', [0, 1, 3])
def test_if_the_sensor_lags_d_samples_then_the_record_fit_finds_d_and_the_model(delay):
    """A known ARX model driven by white noise, its output seen d samples late: the record fit
    with that d recovers the model, and its residual is the smallest."""
    theta = fit_initial_model(TS)
    theta[8] = [0.5, -0.3]
    rng = np.random.default_rng(delay)
    steps = 2000
    u = rng.standard_normal((steps, 2))
    y = np.zeros((steps, 2))
    for k in range(1, steps - 1):
        phi = np.concatenate([y[k], y[k - 1], u[k], u[k - 1], [1.0]])
        y[k + 1] = phi @ theta
    measured = np.zeros_like(y)
    measured[delay:] = y[:steps - delay]
    best, residuals = likely_measurement_delay(measured, u)
    assert best == delay and residuals[delay] < 1e-6
    fit, residual = record_model(measured, u, delay)
    np.testing.assert_allclose(fit, theta, rtol=1e-6, atol=1e-6)
    # The fit's loop with the shipped gains has the radius of the model's own.
    gains = shipped_gains()
    assert record_radius(fit, delay, gains, TS) == pytest.approx(
        record_radius(theta, delay, gains, TS), abs=1e-6)


def test_if_the_record_has_a_lost_sample_then_the_fit_leaves_its_rows_out():
    theta = fit_initial_model(TS)
    rng = np.random.default_rng(3)
    u = rng.standard_normal((800, 2))
    y = np.zeros((800, 2))
    for k in range(1, 799):
        y[k + 1] = np.concatenate([y[k], y[k - 1], u[k], u[k - 1], [1.0]]) @ theta
    y[400, 0] = np.nan
    fit, residual = record_model(y, u, 0)
    np.testing.assert_allclose(fit, theta, rtol=1e-6, atol=1e-6)
    fit, residual = record_model(np.full((800, 2), np.nan), u, 0)
    assert np.all(np.isnan(fit)) and residual == float('inf')
