"""MVSTC on the deterministic, seeded simulation (ROS-free), with the shipped configuration.

Default plant (config/plant.yaml): exact Eq. 27 dynamics, 13 % hysteresis, 0.71 urad rms
sensor noise, u in [-5, +5] V. Controller: config/controller_pid.yaml then
config/controller_mvstc.yaml, as the experiments load them. Errors are true tilt minus
reference over t in [1, 4] s unless stated.
"""

import math

import numpy as np
import pytest

from harness import ROOT
from pos_common.param_spec import params_file_values
from pos_controller.mvstc import Mvstc, MvstcConfig
from pos_stage_model.carma import fit_initial_model
from pos_controller.laws import make_control_law
from pos_controller.parameters import PARAMETERS
from pos_analysis.metrics import staircase, step_responses, tracking_error_stats
from pos_experiment.simulation import compile_law, simulate
from pos_plant_sim.plant import plant_config_from_file
from pos_stage_model.model import discretize, eq27_model
from pos_trajectory.shapes import Ellipse, Staircase, Step

TS = 1e-4
CONFIG = ROOT / 'config'
NOISE_FREE = {'sensor_noise_rms_m': 0.0, 'sensor_quantization_m': 0.0}


def controller(**overrides):
    """The shipped MVSTC under its guard, compiled (the same numbers as the reference:
    test_kernels.py), so that the law simulate() steps is the one the test inspects."""
    values = params_file_values([CONFIG / 'controller_pid.yaml',
                                 CONFIG / 'controller_mvstc.yaml'], 'controller', PARAMETERS,
                                overrides)
    return compile_law(make_control_law(values, TS))


def plant(**overrides):
    return plant_config_from_file(CONFIG / 'plant.yaml', TS, seed=1, overrides=overrides)


def max_errors(data, window=(1.0, 4.0)):
    stats = tracking_error_stats(data.steps, data.truth_rad, data.reference_rad, TS, window)
    return stats['x'].max_abs_urad, stats['y'].max_abs_urad


def test_if_the_initial_model_is_fitted_then_it_predicts_the_exact_zoh_plant():
    """The CARMA fit to Eq. 27's exact ZOH: one-step predictions within 1e-3 of the output."""
    theta = fit_initial_model(TS)
    model = discretize(eq27_model(gain_scale=1.0), TS)
    rng = np.random.default_rng(5)
    u = rng.standard_normal((3000, 2))
    x, y = np.zeros(8), np.zeros((3000, 2))
    for k in range(3000):
        y[k] = model.c @ x
        x = model.ad @ x + model.bd @ u[k]
    phi = np.column_stack([y[1:-1], y[:-2], u[1:-1], u[:-2], np.ones(2998)])
    residual = y[2:] - phi @ theta
    assert np.max(np.abs(residual)) <= 1e-3 * np.max(np.abs(y))
    # B0 is the first Markov parameter of Eq. 27's ZOH, close to Eq. 28's printed b1
    np.testing.assert_allclose(theta[4:6].T, [[23.49, 0.3355], [0.2786, 22.50]], rtol=2e-3)


def test_if_the_weighting_is_the_papers_then_the_scalar_offset_formula_holds():
    """lambda A(1) / (B(1) + lambda A(1)), lambda = mu^2 / b0: about 1 % at mu = 7.5."""
    theta = fit_initial_model(TS)
    a1 = 1 - theta[0, 0] - theta[2, 0]
    b1 = theta[4, 0] + theta[6, 0]
    lam = 7.5**2 / theta[4, 0]
    predicted = lam * a1 / (b1 + lam * a1)
    assert predicted == pytest.approx(0.01, abs=0.002)
    law = Mvstc(MvstcConfig(weighting='paper', mu=7.5, initial_covariance_y=1e-30,
                            initial_covariance_u=1e-30, initial_covariance_c=1e-30,
                            drift_c=0.0), TS)
    hold = Step('x', 100e-6, 0.0)
    data = simulate(plant(hysteresis_model='none', **NOISE_FREE), law, hold, 0.2)
    offset = 1 - data.truth_rad[-1, 0] / 100e-6
    assert offset == pytest.approx(predicted, rel=0.1)


@pytest.mark.parametrize('shape', ['circle', 'ellipse'])
@pytest.mark.parametrize('model', ['bouc_wen', 'prandtl_ishlinskii'])
@pytest.mark.parametrize('noise', [True, False], ids=['noise', 'noise_free'])
def test_if_mvstc_tracks_the_papers_shapes_then_the_error_is_within_5_urad(shape, model, noise):
    phase = 0.0 if shape == 'circle' else math.pi / 5
    overrides = {'hysteresis_model': model, **({} if noise else NOISE_FREE)}
    law = controller()
    data = simulate(plant(**overrides), law, Ellipse(600e-6, 600e-6, 1.0, phase), 4.0)
    assert law.active == 'mvstc' and not law.events       # no fallback: no bursting
    assert max(max_errors(data)) <= 5.0


@pytest.mark.parametrize('axis', ['x', 'y'])
def test_if_a_shaped_200_urad_step_is_commanded_then_it_settles_in_5_ms(axis):
    """Reference shaping outside the law: a 2 ms raised-cosine rise (trajectory_step.yaml)."""
    data = simulate(plant(), controller(), Step(axis, 200e-6, 0.01, rise_s=0.002), 0.06)
    (step,) = step_responses(data.reference_rad, data.truth_rad, TS)
    assert step.axis == axis and step.amplitude_urad == pytest.approx(200.0)
    assert step.settling_time_s <= 0.005
    assert step.overshoot_percent <= 10.0


@pytest.mark.parametrize('size_urad', [15.0, 5.0])
def test_if_a_staircase_is_commanded_then_every_stair_is_resolved_on_both_axes(size_urad):
    data = simulate(plant(), controller(), Staircase('both', size_urad * 1e-6, 0.05, 6), 0.35)
    result = staircase(data.reference_rad, data.truth_rad)
    assert [s.axis for s in result] == ['x', 'y']
    assert all(s.resolved for s in result)


@pytest.mark.parametrize('seed', [1, 2, 3, 4, 5])
def test_if_the_papers_printed_eq30_model_starts_the_loop_then_it_throws_the_stage_off(seed):
    """Eq. 30's A has a root near 2.92: over every seed the loop starts by throwing the stage
    millirad off; then either MVSTC stays at least 70 urad off (seeds 1, 5: hundreds of urad)
    or the guard hands the stage to the PID. The fitted model tracks within a few urad."""
    shape = Ellipse(600e-6, 600e-6, 1.0, 0.0)
    config = plant_config_from_file(CONFIG / 'plant.yaml', TS, seed=seed)
    law = controller(**{'mvstc.initial_model': 'eq30_printed'})
    data = simulate(config, law, shape, 1.0)
    assert max(max_errors(data, (0.0, 0.1))) > 2000.0
    if law.active == 'mvstc':
        assert max(max_errors(data, (0.5, 1.0))) > 70.0
    else:
        assert [code for code, _ in law.events] == ['estimator_fallback']
    fitted = controller()
    assert max(max_errors(simulate(config, fitted, shape, 1.0), (0.5, 1.0))) <= 4.0
    assert fitted.active == 'mvstc' and not fitted.events


def test_if_the_sensor_lags_a_sample_then_the_two_step_predictor_is_needed():
    shape = Ellipse(600e-6, 600e-6, 1.0, 0.0)
    law = controller()
    simulate(plant(sensor_delay_steps=1), law, shape, 1.0)
    assert law.active == 'pid'                             # one-step predictor: falls back
    law = controller(**{'mvstc.measurement_delay_steps': 1})
    data = simulate(plant(sensor_delay_steps=1), law, shape, 1.5)
    assert law.active == 'mvstc'
    assert max(max_errors(data, (1.0, 1.5))) <= 5.0


def test_if_the_law_is_switched_while_running_then_the_input_does_not_jump():
    law = controller()

    def switch(k, running):
        if k == 10000:
            running.select('pid')
        elif k == 15000:
            running.select('mvstc')

    data = simulate(plant(), law, Ellipse(600e-6, 600e-6, 1.0, 0.0), 2.0, switch)
    increments = np.abs(np.diff(data.u_v, axis=0))
    typical = np.percentile(increments[5000:], 99, axis=0)
    for k in (10000, 15000):
        assert np.all(increments[k - 2:k + 3].max(axis=0) <= 3 * typical), k
    assert [code for code, _ in law.events] == ['law_switch', 'law_switch']
    assert max(max_errors(data, (1.8, 2.0))) <= 5.0


@pytest.mark.parametrize('load_at_s, window', [(0.0, (2.0, 4.0)), (2.0, (3.0, 4.0))],
                         ids=['loaded_from_start', 'load_switch_at_2s'])
def test_if_the_antenna_is_mounted_then_mvstc_from_the_unloaded_model_stays_stable(
        load_at_s, window):
    """B0 65x smaller, resonance 8x lower, same params file: rho follows |B0|^0.4 down
    (10 -> about 2) and the loop holds 11-16 urad (seeds 1-3; README)."""
    law = controller()
    data = simulate(plant(antenna_load_at_s=load_at_s), law, Ellipse(600e-6, 600e-6, 1.0, 0.0),
                    4.0)
    assert law.active == 'mvstc' and not law.events
    assert max(max_errors(data, window)) <= 20.0
    b0 = law.b0
    assert np.all(np.diag(b0) < 1.5)           # from 23.5 urad/V towards the loaded 0.36
