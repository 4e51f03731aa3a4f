"""The delay margin (:mod:`pos_simulation.delay_margin`) against independent answers.

- The delayed stage's discrete model (python-control) is the plant's own open-loop response
  with that drive delay (the plant is checked against ``scipy.signal.lsim`` in
  test_drive_delay.py).
- MVSTC frozen, read off the law's compiled step, is the hand-written Eq. 35 controller of
  its estimates (d = 0, no observer, ρ-weighting): U = −(B0⁻¹ / (1 + ρ)) (G0 Y + G1 Y(k−1) +
  B1 U(k−1)), compared as frequency responses.
- The margins are confirmed in simulation, on the stage the analysis models (hysteresis none;
  with and without sensor noise), over seeds: PID and MVSTC (adapting) track at 0.9 × the
  margin and do not at 1.1 ×; the PID on the noise-free stage even at 0.97 and 1.03 ×.
"""

import dataclasses

import control
import numpy as np
import pytest

from harness import ROOT
from pos_common.param_spec import params_file_values
from pos_controller.errors import ControllerConfigError
from pos_controller.laws import make_control_law
from pos_controller.parameters import PARAMETERS
from pos_controller.pid import PID_GAIN_FIELDS, IndependentPid, PidGains
from pos_controller.supervisor import SupervisedController
from pos_plant_sim.plant import StagePlant, plant_config_from_file
from pos_simulation.delay_margin import (delay_margin_s, delayed_stage,
                                         frozen_mvstc_controller)
from pos_simulation.experiment import load_experiment
from pos_simulation.pid_design import delay_tolerant_gains, pid_controller
from pos_simulation.simulation import run_experiment, simulate
from pos_stage_model.model import eq27_model
from pos_trajectory.shapes import Ellipse

TS = 1e-4
CONFIG = ROOT / 'config'
LINEAR = {'hysteresis_model': 'none'}
QUIET = dict(LINEAR, sensor_noise_rms_m=0.0, sensor_quantization_m=0.0)
CIRCLE = Ellipse(600e-6, 600e-6, 1.0, 0.0)


def _values(control_law):
    files = [CONFIG / 'controller_pid.yaml']
    if control_law == 'mvstc':
        files.append(CONFIG / 'controller_mvstc.yaml')
    return params_file_values(files, 'controller', PARAMETERS, {})


def _pid():
    values = _values('pid')
    return pid_controller(PidGains.from_values(values, 'x'), PidGains.from_values(values, 'y'),
                          TS)


@pytest.fixture(scope='module')
def mvstc_run():
    """circle_mvstc without ROS: the law as it stands at the end (its converged model)."""
    return run_experiment(load_experiment(CONFIG / 'experiments/circle_mvstc.yaml'))


@pytest.mark.parametrize('delay_s', [0.0, 3.7e-5, 1e-4, 2.35e-4])
def test_if_the_stage_is_delayed_then_its_model_is_the_plants_response(delay_s):
    plant = plant_config_from_file(CONFIG / 'plant.yaml', TS, seed=1,
                                   overrides=dict(QUIET, drive_delay_s=delay_s))
    u = np.random.default_rng(5).uniform(-3.0, 3.0, (400, 2))
    expected = StagePlant(plant).simulate(u)
    response = control.forced_response(delayed_stage(eq27_model(), TS, delay_s),
                                       U=u.T, T=np.arange(400) * TS)
    np.testing.assert_allclose(response.outputs.T, expected, rtol=0,
                               atol=1e-10 * np.max(np.abs(expected)))


def test_if_mvstc_is_frozen_then_it_is_the_hand_written_eq35_controller(mvstc_run):
    law = mvstc_run.law
    theta = law.state.theta
    g0, g1, b0, b1 = theta[0:2].T, theta[2:4].T, theta[4:6].T, theta[6:8].T
    config = law.config
    b0_initial = law.state.b0_initial
    rho = config.rho * (np.linalg.norm(b0) / np.linalg.norm(b0_initial)) ** config.rho_gain_exponent
    m = np.linalg.inv(b0) / (1.0 + rho)
    frozen = frozen_mvstc_controller(law, TS)
    for frequency in (1.0, 50.0, 700.0, 2000.0, 4999.0):
        z_inv = np.exp(-2j * np.pi * frequency * TS)
        # U = M (G0 + G1 z⁻¹) 1e6 E − M B1 z⁻¹ U  (E = −θ in rad, U in V)
        expected = np.linalg.solve(np.eye(2) + m @ b1 * z_inv, m @ (g0 + g1 * z_inv) * 1e6)
        actual = frozen(np.exp(2j * np.pi * frequency * TS))
        np.testing.assert_allclose(actual, expected, rtol=1e-9)


def _tracking_error_urad(control_law, delay_s, seed, overrides, duration_s=2.0):
    """Largest tracking error over the last second [µrad], and whether MVSTC fell back
    (``control_law`` 'pid', 'mvstc' as shipped, or a law)."""
    law = (make_control_law(_values(control_law), TS) if isinstance(control_law, str)
           else control_law)
    plant = plant_config_from_file(CONFIG / 'plant.yaml', TS, seed=seed,
                                   overrides=dict(overrides, drive_delay_s=delay_s))
    data = simulate(plant, law, CIRCLE, duration_s)
    error = np.max(np.abs(data.truth_rad - data.reference_rad)[len(data.u_v) // 2:]) * 1e6
    fell_back = (isinstance(law, SupervisedController)
                 and bool(law.state.counts[0]['fallen_back']))
    return error, fell_back


def test_if_the_pid_has_its_delay_margin_then_simulation_brackets_it_within_3_percent():
    margin = delay_margin_s(_pid(), TS, max_delay_s=2e-4, resolution_s=1e-6).margin_s
    assert 60e-6 < margin < 100e-6             # 80 µs: less than one period
    inside, _ = _tracking_error_urad('pid', 0.97 * margin, 1, QUIET)
    outside, _ = _tracking_error_urad('pid', 1.03 * margin, 1, QUIET)
    assert inside < 1.0 and outside > 100.0, (inside, outside)
    for seed in (1, 2, 3):
        inside, _ = _tracking_error_urad('pid', 0.9 * margin, seed, LINEAR)
        outside, _ = _tracking_error_urad('pid', 1.1 * margin, seed, LINEAR)
        assert inside < 20.0 and outside > 100.0, (seed, inside, outside)


def test_if_mvstc_has_its_frozen_delay_margin_then_the_adapting_law_brackets_it(mvstc_run):
    result = delay_margin_s(frozen_mvstc_controller(mvstc_run.law, TS), TS,
                            max_delay_s=2e-4, resolution_s=1e-6)
    margin = result.margin_s
    assert result.radius_below < 1.0 < result.radius_above
    assert 20e-6 < margin < 100e-6             # 46 µs
    for seed in (1, 2, 3):
        inside, fell_inside = _tracking_error_urad('mvstc', 0.9 * margin, seed, LINEAR)
        outside, fell_outside = _tracking_error_urad('mvstc', 1.1 * margin, seed, LINEAR)
        assert inside < 20.0 and not fell_inside, (seed, inside)
        assert outside > 100.0 or fell_outside, (seed, outside)


def test_if_the_delay_tolerant_pid_has_its_delay_margin_then_simulation_brackets_it():
    """The notched knee (pid_design.delay_tolerant_gains; docs/latency.md): 645 µs, six
    periods and more; tracks at 0.9 × on the linear stage, seeds 1–3 with sensor noise, and
    loses the circle at 1.1 ×. Its Ms is 2.07 without delay and 2.44 at 100 µs (the knee is
    chosen on the circle's error, not the tuner's Ms ≤ 2)."""
    gains = delay_tolerant_gains()
    result = delay_margin_s(pid_controller(gains, gains, TS), TS, max_delay_s=1e-3,
                            resolution_s=5e-6)
    margin = result.margin_s
    assert 600e-6 < margin < 700e-6, margin
    assert result.radius_below < 1.0 < result.radius_above
    for seed in (1, 2, 3):
        inside, _ = _tracking_error_urad(IndependentPid(gains, gains, TS), 0.9 * margin, seed,
                                         LINEAR)
        outside, _ = _tracking_error_urad(IndependentPid(gains, gains, TS), 1.1 * margin,
                                          seed, LINEAR)
        assert inside < 20.0 and outside > 100.0, (seed, inside, outside)


def test_if_the_delay_tolerant_params_file_is_shipped_then_it_holds_the_knee_on_both_axes():
    """config/controller_pid_delay_tolerant.yaml is delay_tolerant_gains() on both axes, as
    the controller reads it after controller_pid.yaml (the knee has one home, pid_design;
    the file is checked against it)."""
    values = params_file_values([CONFIG / 'controller_pid.yaml',
                                 CONFIG / 'controller_pid_delay_tolerant.yaml'],
                                'controller', PARAMETERS)
    for axis in ('x', 'y'):
        assert PidGains(**{name: values[f'pid_{axis}.{name}'] for name in PID_GAIN_FIELDS}) \
            == delay_tolerant_gains()


def _with_controller(config, params_file=None, **parameters):
    """``config`` with the controller's parameters overridden and ``params_file`` read after
    its own files."""
    node = config.nodes['controller']
    files = node.params_files + ((params_file,) if params_file else ())
    nodes = dict(config.nodes, controller=dataclasses.replace(
        node, params_files=files, parameters={**node.parameters, **parameters}))
    return dataclasses.replace(config, nodes=nodes)


def test_if_the_alternate_rho_is_unset_then_mvstc_weighs_both_models_with_rho():
    """-1 (the default) is ρ for both candidates; a value in (-1, 0) is refused in one
    line."""
    values = _values('mvstc')
    assert values['mvstc.alternate_rho'] == -1.0
    with pytest.raises(ControllerConfigError, match=r"'mvstc.alternate_rho' = -0.5: must be -1"):
        make_control_law(dict(values, **{'mvstc.alternate_rho': -0.5}), TS)


def test_if_the_loaded_candidate_has_its_own_rho_then_frozen_it_is_eq35_with_that_rho():
    """circle_mvstc_loaded with ``mvstc.alternate_rho`` 3 (and the loaded candidate's observer
    off, so that Eq. 35 is the whole law): MVSTC switches to the loaded candidate, and frozen
    there it is the hand-written Eq. 35 controller with ρ = 3 (times (‖B0‖ / ‖B0
    initial‖)^γ, B0 initial the loaded model's), not ρ = 10."""
    config = _with_controller(load_experiment(CONFIG / 'experiments/circle_mvstc_loaded.yaml'),
                              **{'mvstc.alternate_rho': 3.0,
                                 'mvstc.alternate_observer_pole': 0.0})
    law = run_experiment(config).law
    assert law.state.counts[0]['candidate'] == 1 and law.config.rho == 10.0
    theta = law.state.theta
    g0, g1, b0, b1 = theta[0:2].T, theta[2:4].T, theta[4:6].T, theta[6:8].T
    rho = 3.0 * (np.linalg.norm(b0) / np.linalg.norm(law.state.b0_initial)) \
        ** law.config.rho_gain_exponent
    m = np.linalg.inv(b0) / (1.0 + rho)
    frozen = frozen_mvstc_controller(law, TS)
    for frequency in (1.0, 50.0, 700.0, 2000.0, 4999.0):
        z_inv = np.exp(-2j * np.pi * frequency * TS)
        expected = np.linalg.solve(np.eye(2) + m @ b1 * z_inv, m @ (g0 + g1 * z_inv) * 1e6)
        np.testing.assert_allclose(frozen(np.exp(2j * np.pi * frequency * TS)), expected,
                                   rtol=1e-9)


TOLERANT = CONFIG / 'controller_mvstc_delay_tolerant.yaml'
"""The delay-tolerant MVSTC for the unloaded stage (ρ = 300; docs/latency.md)."""


def test_if_the_unloaded_rho_is_300_then_adapting_mvstc_takes_a_period_of_delay():
    """The delay-tolerant file (ρ = 300) on the unloaded stage: frozen, a margin of 157 µs;
    adapting, on the linear stage with sensor noise, seeds 1–3, it tracks with 100 µs of
    drive delay (under 5 µrad, the guard not tripped) and loses the circle (or falls back)
    at 1.1 × the frozen margin. (At 0.9 × it is lost too: adapting under the delay moves
    the estimates off the converged model the margin is computed on; the docs give the
    scan.)"""
    config = _with_controller(load_experiment(CONFIG / 'experiments/circle_mvstc.yaml'),
                              TOLERANT)
    law = run_experiment(config).law
    assert law.config.rho == 300.0
    margin = delay_margin_s(frozen_mvstc_controller(law, TS), TS, max_delay_s=1e-3,
                            resolution_s=1e-6).margin_s
    assert 140e-6 < margin < 170e-6, margin
    values = params_file_values([CONFIG / 'controller_pid.yaml',
                                 CONFIG / 'controller_mvstc.yaml', TOLERANT], 'controller',
                                PARAMETERS, {})
    for seed in (1, 2, 3):
        inside, fell_inside = _tracking_error_urad(make_control_law(values, TS), 100e-6, seed,
                                                   LINEAR)
        outside, fell_outside = _tracking_error_urad(make_control_law(values, TS),
                                                     1.1 * margin, seed, LINEAR)
        assert inside < 5.0 and not fell_inside, (seed, inside)
        assert outside > 100.0 or fell_outside, (seed, outside)
