"""PID against hand computations, and the shipped gains against the exact plant."""

from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy import signal

from pos_controller.pid import IndependentPid, PidGains
from pos_plant_sim.plant import PlantConfig, StagePlant
from pos_stage_model.model import EQ27_PATHS_URAD
from pos_stage_model.units import URAD

ROOT = Path(__file__).resolve().parents[1]
TS = 1e-4


class _Axis:
    """One axis of the PID (x; y runs the same numbers and must give the same)."""

    def __init__(self, gains: PidGains, sample_period_s: float, u_limit_v: float):
        self.pid = IndependentPid(gains, gains, sample_period_s, u_limit_v)

    def update(self, reference, measurement):
        u, saturated, terms = self.pid.update(np.full(2, reference), np.full(2, measurement))
        assert u[0] == u[1] and saturated[0] == saturated[1]
        assert np.array_equal(terms[:3], terms[3:])
        return u[0], saturated[0], tuple(terms[:3])


def test_if_three_steps_are_computed_by_hand_then_the_pid_matches():
    # Ts = 1 ms, tau = 1 ms -> alpha = 0.5; see the module docstring's law.
    pid = _Axis(PidGains(2.0, 100.0, 0.01, 1e-3), 1e-3, u_limit_v=10.0)
    u1, _, terms1 = pid.update(1.0, 0.0)    # P 2, I 0.1, D 0
    u2, _, terms2 = pid.update(1.0, 0.5)    # P 1, I 0.15, D -0.01*0.5*500 = -2.5
    u3, _, terms3 = pid.update(1.0, 0.75)   # P 0.5, I 0.175, D 0.5*-2.5 - 0.01*0.5*250
    assert terms1 == pytest.approx((2.0, 0.1, 0.0))
    assert terms2 == pytest.approx((1.0, 0.15, -2.5))
    assert terms3 == pytest.approx((0.5, 0.175, -2.5))
    assert (u1, u2, u3) == pytest.approx((2.1, -1.35, -1.825))


def test_if_the_output_saturates_then_the_integrator_stops_at_the_limit_and_recovers_at_once():
    pid = _Axis(PidGains(0.0, 1000.0, 0.0, 0.0), 1e-3, u_limit_v=1.0)
    for _ in range(100):
        u, saturated, (_, integral, _) = pid.update(10.0, 0.0)
    assert (u, saturated, integral) == (1.0, True, pytest.approx(1.0))
    u, _, _ = pid.update(-10.0, 0.0)  # without anti-windup the integral would be 100 V
    assert u == -1.0


def test_if_the_gains_are_retuned_between_steps_then_the_next_step_uses_them_and_says_when():
    """The gains are double-buffered: a retune writes the inactive slot, and the kernel takes
    it at the start of the next step, recording that step; the integrator keeps its value."""
    from pos_controller.parameters import PARAMETERS
    values = dict(PARAMETERS.defaults(), control_law='pid')
    pid = IndependentPid(PidGains.from_values(values, 'x'), PidGains.from_values(values, 'y'),
                         1e-3)
    for _ in range(3):
        pid.update(np.full(2, 1e-6), np.zeros(2))
    integral = pid.state.axes['integral'].copy()
    control = pid.state.control[0]
    pid.retune(dict(values, **{'pid_x.kp_v_per_rad': 1000.0}), ['pid_x.kp_v_per_rad'])
    assert control['pending'] and control['active'] == 0 and control['landed_step'] == -1
    assert pid.state.params[0]['kp'][0] == 0.0 and pid.state.params[1]['kp'][0] == 1000.0
    _, _, terms = pid.update(np.full(2, 1e-6), np.zeros(2))
    assert not control['pending'] and control['active'] == 1 and control['landed_step'] == 3
    assert terms[0] == pytest.approx(1000.0 * 1e-6) and terms[3] == 0.0   # P, x only
    assert terms[1] == pytest.approx(integral[0] + values['pid_x.ki_v_per_rad_s'] * 1e-3 * 1e-6)


def _shipped_gains():
    params = yaml.safe_load((ROOT / 'config' / 'controller_pid.yaml').read_text())
    values = params['/**/controller']['ros__parameters']
    return [PidGains(**{name: float(value) for name, value in values[f'pid_{axis}'].items()})
            for axis in 'xy']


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


def _loop(gains: PidGains, path_name: str):
    """L(z) of one axis as python-control transfer functions (independent of pid_design):
    Eq. 27's path discretised by scipy (ZOH), the PID as implemented."""
    import control
    path = EQ27_PATHS_URAD[path_name]
    num_g, den_g, _ = signal.cont2discrete(([path.gain * URAD], [1, path.a1, path.a0]), TS,
                                           method='zoh')
    plant = control.tf(num_g.ravel(), den_g, TS)
    alpha = gains.derivative_filter_s / (gains.derivative_filter_s + TS)
    z = control.tf([1, 0], [1], TS)
    pid = (gains.kp_v_per_rad + gains.ki_v_per_rad_s * TS * z / (z - 1)
           + gains.kd_v_s_per_rad * (1 - alpha) / TS * (z - 1) / (z - alpha))
    return pid * plant, plant, pid


@pytest.mark.parametrize('axis, path_name', [('x', 'xx'), ('y', 'yy')])
def test_if_python_control_checks_the_shipped_loop_then_its_margins_hold(axis, path_name):
    """Ms <= 2 (so gain margin >= 6 dB, phase margin >= 29 deg), a stable loop, and the
    loop gain at 1 Hz the design states (|L| = 804 / 827), by python-control."""
    import control
    gains = _shipped_gains()['xy'.index(axis)]
    loop, _, _ = _loop(gains, path_name)
    frequencies = np.logspace(-1, np.log10(0.5 / TS), 200000)
    response = control.frequency_response(loop, 2 * np.pi * frequencies)
    sensitivity = np.abs(1 / (1 + response.complex))
    assert np.max(sensitivity) <= 2.0 and np.max(sensitivity) > 1.98    # at the limit
    gain_margin, phase_margin, *_ = control.stability_margins(loop)
    assert 20 * np.log10(gain_margin) >= 6.0 and phase_margin >= 29.0
    assert np.all(np.abs(control.feedback(loop, 1).poles()) < 1.0)
    one_hz = abs(control.frequency_response(loop, [2 * np.pi]).complex[0])
    assert one_hz == pytest.approx({'x': 804.2, 'y': 826.6}[axis], rel=1e-3)


def test_if_the_pid_tracks_the_circle_on_the_linear_stage_then_the_loop_predicts_its_error():
    """Error e = y − r with the controller aiming at r(k+1) and the derivative on y:
    E = (G C_r z / (1 + G C) − 1) R, C_r = Ki Ts z / (z − 1). At 1 Hz on 600 urad this is
    0.37 urad, half of 600 / |L(1 Hz)| (the one-step preview cancels part of the lag); the
    simulated circle shows it."""
    import control
    from pos_simulation.simulation import simulate
    from pos_plant_sim.plant import plant_config_from_file
    from pos_analysis.metrics import tracking_error_stats
    from pos_trajectory.shapes import Ellipse
    gains = _shipped_gains()
    config = plant_config_from_file(ROOT / 'config' / 'plant.yaml', TS, seed=1, overrides={
        'hysteresis_model': 'none', 'sensor_noise_rms_m': 0.0, 'sensor_quantization_m': 0.0})
    data = simulate(config, IndependentPid(*gains, TS), Ellipse(600e-6, 600e-6, 1.0, 0.0), 2.0)
    stats = tracking_error_stats(data.steps, data.truth_rad, data.reference_rad, TS, (1.0, 2.0))
    z = control.tf([1, 0], [1], TS)
    for axis, path_name, axis_gains in (('x', 'xx', gains[0]), ('y', 'yy', gains[1])):
        loop, plant, _ = _loop(axis_gains, path_name)
        reference_path = axis_gains.ki_v_per_rad_s * TS * z / (z - 1)
        error = plant * reference_path * z / (1 + loop) - 1
        predicted = 600.0 * abs(control.frequency_response(error, [2 * np.pi]).complex[0])
        assert 0.3 < predicted < 600.0 / {'x': 804.2, 'y': 826.6}[axis]
        assert stats[axis].max_abs_urad == pytest.approx(predicted, rel=0.03), axis


@pytest.mark.parametrize('rise_s, settling_s, overshoot_percent', [
    (0.002, 0.0026, 5.0),      # shaped as the step experiments are: 2.2-2.3 ms, 3.8-4.2 %
    (0.0, 0.0058, 60.0),       # a jump: 4.4-5.0 ms, 50-52 % (the integral action's price)
], ids=['shaped', 'jump'])
@pytest.mark.parametrize('axis', ['x', 'y'])
def test_if_the_pid_steps_200_urad_then_settling_and_overshoot_are_the_achieved_ones(
        axis, rise_s, settling_s, overshoot_percent):
    """Default stage (Bouc-Wen, sensor noise), seeds 1-5; limits 15 % above the worst."""
    from pos_analysis.metrics import step_responses
    from pos_simulation.simulation import simulate
    from pos_plant_sim.plant import plant_config_from_file
    from pos_trajectory.shapes import Step
    for seed in range(1, 6):
        config = plant_config_from_file(ROOT / 'config' / 'plant.yaml', TS, seed=seed)
        data = simulate(config, IndependentPid(*_shipped_gains(), TS),
                        Step(axis, 200e-6, 0.01, rise_s=rise_s), 0.06)
        (step,) = step_responses(data.reference_rad, data.truth_rad, TS)
        assert step.axis == axis and step.amplitude_urad == pytest.approx(200.0)
        assert step.settling_time_s <= settling_s, seed
        assert step.overshoot_percent <= overshoot_percent, seed
        assert step.cross_axis_peak_urad <= 3.1, seed      # 1.6-2.7 urad


def _closed_loop_matrix(gains_x: PidGains, gains_y: PidGains) -> np.ndarray:
    """The 2×2 loop as one matrix, written out by hand (independent of pid_design, which
    takes python-control's feedback): the state is the plant's 8 (Eq. 27's ZOH by scipy's
    expm) and each PID's integral, derivative and last measurement; r = 0."""
    from scipy.linalg import expm
    from pos_stage_model.model import eq27_model
    a, b, c, _ = eq27_model().matrices()        # rad/V
    n = a.shape[0]
    block = expm(np.block([[a, b], [np.zeros((2, n + 2))]]) * TS)
    ad, bd = block[:n, :n], block[:n, n:]
    closed, inputs = np.zeros((n + 6, n + 6)), []
    for axis, gains in enumerate((gains_x, gains_y)):
        alpha = gains.derivative_filter_s / (gains.derivative_filter_s + TS)
        integral, derivative, previous = n + 3 * axis, n + 3 * axis + 1, n + 3 * axis + 2
        kd = gains.kd_v_s_per_rad * (1 - alpha) / TS
        closed[derivative, derivative], closed[derivative, previous] = alpha, kd
        closed[derivative, :n] = -kd * c[axis]
        closed[integral, integral] = 1.0
        closed[integral, :n] = -gains.ki_v_per_rad_s * TS * c[axis]
        closed[previous, :n] = c[axis]
        inputs.append(closed[integral] + closed[derivative]
                      - gains.kp_v_per_rad * np.concatenate([c[axis], np.zeros(6)]))
    closed[:n] = np.hstack([ad, np.zeros((n, 6))]) + bd @ np.array(inputs)
    return closed


def test_if_pid_design_computes_the_loop_then_it_equals_the_hand_built_closed_loop():
    """pid_design's figures against independent ones, for the shipped gains and, worst case,
    for 100 seeded random gains over the tuner's whole search box: the coupled spectral
    radius against the hand-built matrix, one axis's against the test's own python-control
    loop (scipy's ZOH)."""
    import control
    from pos_simulation import pid_design
    rng = np.random.default_rng(2024)
    cases = [_shipped_gains()] + [
        tuple(pid_design._gains([rng.uniform(lo, hi) for lo, hi in pid_design._BOUNDS], TS)
              for _ in 'xy') for _ in range(100)]
    worst_coupled = worst_axis = 0.0
    for gains_x, gains_y in cases:
        expected = np.max(np.abs(np.linalg.eigvals(_closed_loop_matrix(gains_x, gains_y))))
        got = pid_design.coupled_pole_radius(gains_x, gains_y, TS)
        worst_coupled = max(worst_coupled, abs(got - expected) / expected)
        loop, _, _ = _loop(gains_x, 'xx')
        expected = np.max(np.abs(control.feedback(loop, 1).poles()))
        got = pid_design.loop_figures(gains_x, EQ27_PATHS_URAD['xx'], TS).pole_radius
        worst_axis = max(worst_axis, abs(got - expected) / expected)
    # Achieved 6e-15 and 8e-11 (polynomial roots); the coupled one 4e-12 when the plant's
    # discretisation is perturbed by 1e-12 in its last bits (make test-perturbed), which the
    # hand-built matrix's own expm is not: 1e-9 holds on any CPU, and a wrong matrix entry
    # moves the radius by far more.
    assert worst_coupled < 1e-9 and worst_axis < 1e-9
    assert pid_design.coupled_pole_radius(*_shipped_gains(), TS) < 1.0
