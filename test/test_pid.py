"""PID against hand computations, and the shipped gains against the exact plant."""

from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy import signal

from pos_controller.pid import AxisPid, IndependentPid, PidGains
from pos_plant_sim.plant import PlantConfig, StagePlant
from pos_stage_model.model import EQ27_PATHS_URAD
from pos_stage_model.units import URAD

ROOT = Path(__file__).resolve().parents[1]
TS = 1e-4


def test_if_three_steps_are_computed_by_hand_then_the_pid_matches():
    # Ts = 1 ms, tau = 1 ms -> alpha = 0.5; see the module docstring's law.
    pid = AxisPid(PidGains(2.0, 100.0, 0.01, 1e-3), 1e-3, u_limit_v=10.0)
    u1, _, terms1 = pid.update(1.0, 0.0)    # P 2, I 0.1, D 0
    u2, _, terms2 = pid.update(1.0, 0.5)    # P 1, I 0.15, D -0.01*0.5*500 = -2.5
    u3, _, terms3 = pid.update(1.0, 0.75)   # P 0.5, I 0.175, D 0.5*-2.5 - 0.01*0.5*250
    assert terms1 == pytest.approx((2.0, 0.1, 0.0))
    assert terms2 == pytest.approx((1.0, 0.15, -2.5))
    assert terms3 == pytest.approx((0.5, 0.175, -2.5))
    assert (u1, u2, u3) == pytest.approx((2.1, -1.35, -1.825))


def test_if_the_output_saturates_then_the_integrator_stops_at_the_limit_and_recovers_at_once():
    pid = AxisPid(PidGains(0.0, 1000.0, 0.0, 0.0), 1e-3, u_limit_v=1.0)
    for _ in range(100):
        u, saturated, (_, integral, _) = pid.update(10.0, 0.0)
    assert (u, saturated, integral) == (1.0, True, pytest.approx(1.0))
    u, _, _ = pid.update(-10.0, 0.0)  # without anti-windup the integral would be 100 V
    assert u == -1.0


def _shipped_gains():
    params = yaml.safe_load((ROOT / 'config' / 'controller_pid.yaml').read_text())
    values = params['controller']['ros__parameters']
    return [PidGains(**values[f'pid_{axis}']) for axis in 'xy']


def test_shipped_gains_give_stable_axis_loops_checked_with_scipy_polynomials():
    for gains, name in zip(_shipped_gains(), ('xx', 'yy'), strict=True):
        path = EQ27_PATHS_URAD[name]
        num_g, den_g, _ = signal.cont2discrete(([path.gain * URAD], [1, path.a1, path.a0]),
                                               TS, method='zoh')
        alpha = gains.derivative_filter_s / (gains.derivative_filter_s + TS)
        # C(z) = kp + ki Ts z/(z - 1) + kd (1 - alpha)/Ts (z - 1)/(z - alpha), over (z-1)(z-a)
        num_c = np.polyadd(np.polyadd(gains.kp_v_per_rad * np.polymul([1, -1], [1, -alpha]),
                                      gains.ki_v_per_rad_s * TS * np.polymul([1, 0],
                                                                             [1, -alpha])),
                           gains.kd_v_s_per_rad * (1 - alpha) / TS
                           * np.polymul([1, -1], [1, -1]))
        den_c = np.polymul([1, -1], [1, -alpha])
        characteristic = np.polyadd(np.polymul(den_c, den_g), np.polymul(num_c, num_g.ravel()))
        assert np.max(np.abs(np.roots(characteristic))) < 1.0


def test_shipped_gains_track_a_step_on_the_coupled_plant():
    gains_x, gains_y = _shipped_gains()
    pid = IndependentPid(gains_x, gains_y, TS)
    plant = StagePlant(PlantConfig(sample_period_s=TS))
    target = np.array([100e-6, -50e-6])
    for _ in range(3000):  # 0.3 s
        u, _, _ = pid.update(target, plant.outputs().measured_rad)
        plant.advance(u)
    np.testing.assert_allclose(plant.outputs().theta_rad, target, atol=0.5e-6)


def test_if_the_shipped_params_file_lists_the_pid_gains_then_they_are_the_declared_defaults():
    """One source: the ParamSpec defaults are the tuned gains that controller_pid.yaml shows."""
    from pos_controller.parameters import PARAMETERS
    shipped = _shipped_gains()
    for axis, gains in zip('xy', shipped, strict=True):
        assert PidGains.from_values(PARAMETERS.defaults(), axis) == gains
