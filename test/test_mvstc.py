"""MVSTC on the deterministic, seeded simulation (ROS-free), with the shipped configuration.

Default plant (config/plant.yaml): exact Eq. 27 dynamics, 13 % hysteresis, 0.71 urad rms
sensor noise, u in [-5, +5] V. Controller: config/controller_pid.yaml then
config/controller_mvstc.yaml, as the experiments load them. Errors are true tilt minus
reference over t in [1, 4] s unless stated.
"""

import math
from dataclasses import replace

import numpy as np
import pytest

from harness import ROOT
from pos_common.param_spec import params_file_values
from pos_controller.open_loop import OpenLoop
from pos_stage_model.carma import fit_initial_model
from pos_controller.laws import make_control_law
from pos_controller.parameters import PARAMETERS
from pos_analysis.metrics import staircase, step_responses, tracking_error_stats
from pos_simulation.simulation import simulate
from pos_simulation.sweeps import ADAPT_EVERYTHING
from pos_plant_sim.plant import plant_config_from_file
from pos_stage_model.model import discretize, eq27_model
from pos_trajectory.shapes import Ellipse, Staircase, Step
from pos_stage_model.units import URAD

TS = 1e-4
CONFIG = ROOT / 'config'
NOISE_FREE = {'sensor_noise_rms_m': 0.0, 'sensor_quantization_m': 0.0}


def controller(**overrides):
    """The shipped MVSTC under its guard."""
    values = params_file_values([CONFIG / 'controller_pid.yaml',
                                 CONFIG / 'controller_mvstc.yaml'], 'controller', PARAMETERS,
                                overrides)
    return make_control_law(values, TS)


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
    law = make_control_law(dict(PARAMETERS.defaults(), **{
        'control_law': 'mvstc', 'mvstc.weighting': 'paper', 'mvstc.mu': 7.5,
        'mvstc.initial_covariance_y': 1e-30, 'mvstc.initial_covariance_u': 1e-30,
        'mvstc.initial_covariance_c': 1e-30, 'mvstc.drift_c': 0.0,
        'guard.enabled': False}), TS)       # the law alone
    hold = Step('x', 100e-6, 0.0)
    data = simulate(plant(hysteresis_model='none', **NOISE_FREE), law, hold, 0.2)
    offset = 1 - data.truth_rad[-1, 0] / 100e-6
    assert offset == pytest.approx(predicted, rel=0.1)


# Worst max |e| over seeds 1-10 (noise) or the one deterministic run (noise-free), as
# achieved [urad]; the tests allow 15 % above.
TRACKING_ACHIEVED = {
    ('circle', 'bouc_wen', True): 3.81, ('circle', 'bouc_wen', False): 1.25,
    ('circle', 'prandtl_ishlinskii', True): 3.43, ('circle', 'prandtl_ishlinskii', False): 0.76,
    ('ellipse', 'bouc_wen', True): 4.48, ('ellipse', 'bouc_wen', False): 1.31,
    ('ellipse', 'prandtl_ishlinskii', True): 3.64,
    ('ellipse', 'prandtl_ishlinskii', False): 0.80,
}
MARGIN = 1.15


def worst_over_seeds(make_law, shape, duration_s, window, seeds, **overrides):
    """(worst max |e| over ``seeds``, the laws) of ``make_law()`` on the stage."""
    worst, laws = 0.0, []
    for seed in seeds:
        config = plant_config_from_file(CONFIG / 'plant.yaml', TS, seed=seed,
                                        overrides=overrides)
        law = make_law()
        data = simulate(config, law, shape, duration_s)
        worst = max(worst, *max_errors(data, window))
        laws.append(law)
    return worst, laws


@pytest.mark.parametrize('shape', ['circle', 'ellipse'])
@pytest.mark.parametrize('model', ['bouc_wen', 'prandtl_ishlinskii'])
@pytest.mark.parametrize('noise', [True, False], ids=['noise', 'noise_free'])
def test_if_mvstc_tracks_the_papers_shapes_then_the_worst_error_is_the_achieved_one(
        shape, model, noise):
    phase = 0.0 if shape == 'circle' else math.pi / 5
    overrides = {'hysteresis_model': model, **({} if noise else NOISE_FREE)}
    worst, laws = worst_over_seeds(controller, Ellipse(600e-6, 600e-6, 1.0, phase), 4.0,
                                   (1.0, 4.0), range(1, 11) if noise else [1], **overrides)
    assert all(law.active == 'mvstc' and not law.events for law in laws)   # no bursting
    assert worst <= MARGIN * TRACKING_ACHIEVED[shape, model, noise]


@pytest.mark.parametrize('axis', ['x', 'y'])
def test_if_a_shaped_200_urad_step_is_commanded_then_it_settles_in_5_ms(axis):
    """Reference shaping outside the law: a 2 ms raised-cosine rise (trajectory_step.yaml).
    Achieved over seeds 1-5: settling 4.7-4.8 ms, overshoot 0.8-1.2 %."""
    for seed in range(1, 6):
        config = plant_config_from_file(CONFIG / 'plant.yaml', TS, seed=seed)
        data = simulate(config, controller(), Step(axis, 200e-6, 0.01, rise_s=0.002), 0.06)
        (step,) = step_responses(data.reference_rad, data.truth_rad, TS)
        assert step.axis == axis and step.amplitude_urad == pytest.approx(200.0)
        assert step.settling_time_s <= 0.0050, seed
        assert step.overshoot_percent <= 1.5, seed


@pytest.mark.parametrize('size_urad', [15.0, 5.0])
def test_if_a_staircase_is_commanded_then_every_stair_is_resolved_on_both_axes(size_urad):
    data = simulate(plant(), controller(), Staircase('both', size_urad * 1e-6, 0.05, 6), 0.35)
    result = staircase(data.reference_rad, data.truth_rad)
    assert [s.axis for s in result] == ['x', 'y']
    assert all(s.resolved for s in result)


@pytest.mark.parametrize('seed', [1, 2, 3, 4, 5])
def test_if_the_papers_printed_eq30_model_starts_the_loop_then_it_throws_the_stage_off(seed):
    """Eq. 30's A has a root near 2.92 (model switching off, as the paper): over every seed
    the loop starts by throwing the stage millirad off (2200-3200 urad), the guard trips
    within 0.1 s, and no PID gains are stable on the record of that start: the guard holds
    the last healthy input (717-759 urad off on the circle, bounded). The fitted model
    tracks within a few urad."""
    shape = Ellipse(600e-6, 600e-6, 1.0, 0.0)
    config = plant_config_from_file(CONFIG / 'plant.yaml', TS, seed=seed)
    law = controller(**{'mvstc.initial_model': 'eq30_printed', 'mvstc.model_switching': False})
    data = simulate(config, law, shape, 1.0)
    assert max(max_errors(data, (0.0, 0.1))) > 2000.0
    assert [code for code, _ in law.events] == ['estimator_fallback']
    assert 'MVSTC -> hold' in law.events[0][1] and law.active == 'hold'
    assert max(max_errors(data, (0.5, 1.0))) <= MARGIN * 759.4
    fitted = controller()
    assert max(max_errors(simulate(config, fitted, shape, 1.0), (0.5, 1.0))) <= 4.0
    assert fitted.active == 'mvstc' and not fitted.events


def test_if_the_sensor_lags_a_sample_then_the_guard_names_the_delay_and_a_stable_pid_holds():
    """A one-sample sensor delay nobody configured: the one-step predictor saturates, the
    guard trips, says a delay of 1 fits the record and which parameter sets it, and hands
    over to the PID scaled to be stable, with 12 dB of gain margin, on that record (x 1/128:
    105-115 urad once recovered, t in [1, 1.5] s, over seeds 1-10; the configured PID on the
    delayed stage diverges)."""
    shape = Ellipse(600e-6, 600e-6, 1.0, 0.0)
    worst = 0.0
    for seed in range(1, 11):
        law = controller()
        data = simulate(plant_config_from_file(CONFIG / 'plant.yaml', TS, seed=seed,
                                               overrides={'sensor_delay_steps': 1}),
                        law, shape, 1.5)
        codes = [code for code, _ in law.events]
        assert codes == ['estimator_fallback', 'measurement_delay_suspected'], seed
        assert 'set mvstc.measurement_delay_steps to 1' in law.events[1][1]
        assert 'PID gains x 0.0078125' in law.events[0][1] and law.active == 'pid'
        worst = max(worst, *max_errors(data, (1.0, 1.5)))
    assert worst <= MARGIN * 115.4


def test_if_the_sensor_lags_a_sample_then_the_two_step_predictor_is_needed():
    shape = Ellipse(600e-6, 600e-6, 1.0, 0.0)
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


# Worst max |e| with the antenna mounted from the start, t in [2, 4] s, seeds 1-10 [urad].
LOADED_ACHIEVED = {'bouc_wen': 2.56, 'prandtl_ishlinskii': 3.09}


@pytest.mark.parametrize('model', ['bouc_wen', 'prandtl_ishlinskii'])
def test_if_the_antenna_is_mounted_from_the_start_then_mvstc_switches_and_holds_3_urad(model):
    """Started from the unloaded model, MVSTC switches to the loaded candidate (B0 65x
    smaller, modes at 87 Hz) within milliseconds, once, and with the observer polynomial
    holds the circle within 2.2-3.1 urad over seeds 1-10 (the issue's goal: 10)."""
    shape = Ellipse(600e-6, 600e-6, 1.0, 0.0)
    worst, laws = worst_over_seeds(controller, shape, 4.0, (2.0, 4.0), range(1, 11),
                                   hysteresis_model=model, antenna_load_at_s=0.0)
    for law in laws:
        assert [code for code, _ in law.events] == ['model_switch']
        assert law.active == 'mvstc' and np.all(np.diag(law.b0) < 0.4)   # loaded: 0.36
    assert worst <= MARGIN * LOADED_ACHIEVED[model]


MOUNT_TIMES_S = (0.5, 1.1, 1.7, 2.3, 2.5)


@pytest.mark.parametrize('model', ['bouc_wen', 'prandtl_ishlinskii'])
def test_if_the_antenna_is_mounted_at_any_time_then_the_error_settles_within_the_goal(model):
    """Mounted at 0.5-2.5 s of the 4 s circle (seeds 1-3): within 20 urad from 0.3 s after
    the mount and 10 urad from 1 s after (achieved: 2.7 / 3.7 urad worst from 0.3 s after;
    the report sweeps 21 mount times over seeds 1-10)."""
    shape = Ellipse(600e-6, 600e-6, 1.0, 0.0)
    after_03 = after_1 = 0.0
    for mount in MOUNT_TIMES_S:
        for seed in (1, 2, 3):
            config = plant_config_from_file(CONFIG / 'plant.yaml', TS, seed=seed, overrides={
                'hysteresis_model': model, 'antenna_load_at_s': mount})
            law = controller()
            data = simulate(config, law, shape, 4.0)
            assert [code for code, _ in law.events] == ['model_switch'], (mount, seed)
            after_03 = max(after_03, *max_errors(data, (mount + 0.3, 4.0)))
            after_1 = max(after_1, *max_errors(data, (mount + 1.0, 4.0)))
    assert after_03 <= 20.0 and after_1 <= 10.0
    assert after_03 <= MARGIN * MOUNT_ACHIEVED[model]


MOUNT_ACHIEVED = {'bouc_wen': 2.68, 'prandtl_ishlinskii': 3.70}


def test_if_the_antenna_is_mounted_after_30_s_then_it_is_learned_as_fast():
    """The switch does not depend on how long the run has been going: mounted after 30 s of
    the unloaded circle, as at 2 s (seeds 1, 2)."""
    shape = Ellipse(600e-6, 600e-6, 1.0, 0.0)
    worst, laws = worst_over_seeds(controller, shape, 31.5, (30.3, 31.5), (1, 2),
                                   antenna_load_at_s=30.0)
    assert all([code for code, _ in law.events] == ['model_switch'] for law in laws)
    assert worst <= MARGIN * LATE_MOUNT_ACHIEVED


LATE_MOUNT_ACHIEVED = 2.31


FROZEN = {'mvstc.initial_covariance_y': 1e-30, 'mvstc.initial_covariance_u': 1e-30,
          'mvstc.initial_covariance_c': 1e-30, 'mvstc.drift_c': 0.0}


def test_if_the_implicit_form_starts_from_the_exact_parameters_then_it_is_the_explicit_law():
    """Eq. 37 estimates H = B0 + B0⁻ᵀΛᵀΛ directly; with the initial model frozen it must give
    the explicit paper law's input (Eq. 36 solved with the same B0) at every step."""
    shape = Ellipse(600e-6, 600e-6, 1.0, 0.0)
    paper = {'mvstc.weighting': 'paper', **FROZEN}
    explicit = simulate(plant(), controller(**paper), shape, 0.5)
    implicit = simulate(plant(), controller(**paper, **{'mvstc.form': 'implicit',
                                                       'mvstc.model_switching': False}),
                        shape, 0.5)
    np.testing.assert_allclose(implicit.u_v, explicit.u_v, rtol=1e-9, atol=1e-12)


def test_if_the_implicit_form_adapts_on_the_circle_then_it_holds_the_papers_offset():
    """Adapting, over seeds 1-10: 9.0-9.6 urad, the paper weighting's static offset (about
    6 urad, the test above) plus noise; never bursts."""
    worst, laws = worst_over_seeds(
        lambda: controller(**{'mvstc.weighting': 'paper', 'mvstc.form': 'implicit',
                               'mvstc.model_switching': False}),
        Ellipse(600e-6, 600e-6, 1.0, 0.0), 4.0, (1.0, 4.0), range(1, 11))
    assert all(law.active == 'mvstc' and not law.events for law in laws)
    assert 7.0 < worst <= MARGIN * 9.6


def test_if_the_estimator_is_least_squares_then_it_tracks_but_is_biased_by_sensor_noise():
    """Least squares equals IV on the unloaded circle (3.5-3.8 urad over seeds 1-10), but its
    estimates are biased under sensor noise (errors in variables: at 10 kHz the step-to-step
    change of Y is far below the noise in the regressor), which is why IV is the default. The
    bias, measured: fitted by least squares (what the RLS converges to without drift or
    forgetting: test_rls.py) on the loaded stage's record under the circle's excitation, open
    loop, A(1) = 1 - g0 - g1 of the xx row comes out near 0.5 on every seed, against 0.003 for
    the stage (and 0.003 from the noise-free record): the model takes the noise for fast
    dynamics. With the antenna mounted at 2 s (model switching off) IV holds every seed (worst
    30.4 urad over the last second, seed 3; model switching brings it to 3: the tests above).
    No outcome here hangs on one trajectory: each claim holds for every seed with a wide
    margin (whether least squares, biased, also loses the stage on some seed does: it did on
    one CPU and not on another, so it is not asserted)."""
    # The estimator alone, as the paper, under the loose guard of before the checked
    # fallback (the shipped guard hands the adaptation transient to a safe PID).
    adapting = {**ADAPT_EVERYTHING, 'mvstc.outlier_threshold_sigma': 0.0}
    ls = {'mvstc.estimator': 'least_squares', **adapting}
    shape = Ellipse(600e-6, 600e-6, 1.0, 0.0)
    worst, _ = worst_over_seeds(lambda: controller(**ls), shape, 4.0, (1.0, 4.0),
                                range(1, 11))
    assert worst <= MARGIN * 3.81
    true_a1 = _a_at_1(fit_initial_model(TS, 0, LOADED_HZ))
    assert true_a1 == pytest.approx(0.003, abs=0.0005)
    drive = OpenLoop((1 / 240.6e-6, 1 / 235.0e-6))
    biased = []
    for seed in range(1, 11):
        stage = plant_config_from_file(CONFIG / 'plant.yaml', TS, seed=seed, overrides={
            'antenna_load_at_s': 0.0, 'hysteresis_model': 'none'})
        data = simulate(stage, drive, shape, 2.0)
        biased.append(_a_at_1(_least_squares_fit(data.measured_rad / URAD, data.u_v)))
        if seed == 1:
            clean = simulate(replace(stage, sensor=replace(stage.sensor, noise_rms_m=0.0,
                                                           quantization_m=0.0)),
                             drive, shape, 2.0)
            assert _a_at_1(_least_squares_fit(clean.measured_rad / URAD, clean.u_v)) == \
                pytest.approx(true_a1, abs=1e-4)
    assert min(biased) > 0.3 and max(biased) < 0.8, biased
    held, laws = worst_over_seeds(lambda: controller(**adapting), shape, 4.0, (3.0, 4.0),
                                  range(1, 11), antenna_load_at_s=2.0)
    assert held <= MARGIN * 30.4 and all(law.active == 'mvstc' for law in laws)


LOADED_HZ = 87.0


def _least_squares_fit(measured_urad, u_v):
    """Θ of Y(k+1) = G0 Y(k) + G1 Y(k-1) + B0 U(k) + B1 U(k-1) + c by batch least squares."""
    k = np.arange(1, len(u_v) - 1)
    phi = np.column_stack([measured_urad[k], measured_urad[k - 1], u_v[k], u_v[k - 1],
                           np.ones(len(k))])
    theta, *_ = np.linalg.lstsq(phi, measured_urad[k + 1], rcond=None)
    return theta


def _a_at_1(theta):
    """1 - g0 - g1 of the xx row: the AR part's static gain (small for a slow stage)."""
    return 1.0 - theta[0, 0] - theta[2, 0]


def test_if_every_prediction_error_is_inside_the_dead_zone_then_the_estimator_never_updates():
    shape = Ellipse(600e-6, 600e-6, 1.0, 0.0)
    still = controller(**{'mvstc.dead_zone_urad': 1000.0, 'mvstc.model_switching': False})
    initial = still.theta.copy()
    simulate(plant(), still, shape, 0.05)
    assert still.counts['updates'] == 0
    np.testing.assert_array_equal(still.theta, initial)
    learning = controller()
    simulate(plant(), learning, shape, 0.05)
    assert learning.counts['updates'] == 500 - 3    # from the third step on (φ needs Y(k-1))
    # 2 urad (about 2 sigma of the prediction error under the sensor noise): some skipped
    some = controller(**{'mvstc.dead_zone_urad': 2.0})
    simulate(plant(), some, shape, 0.05)
    assert 0 < some.counts['updates'] < 497 // 2


def _faulty_loop(law, fault, steps=2000, seed=1):
    """The loop by hand with ``fault(k, measured) -> measured`` on the sensor; returns
    [(step, code, text)] of the law's events."""
    from pos_plant_sim.plant import StagePlant
    stage = StagePlant(plant_config_from_file(CONFIG / 'plant.yaml', TS, seed=seed))
    shape = Ellipse(600e-6, 600e-6, 1.0, 0.0)
    reference = np.column_stack(shape.sample(np.arange(steps + 1) * TS))
    events = []
    for k in range(steps):
        measured = fault(k, stage.outputs().measured_rad.copy())
        output = law.update(reference[k + 1], measured)
        events += [(k, code, text) for code, text in law.take_events()]
        stage.advance(np.nan_to_num(np.asarray(output[0], dtype=float)))
    return events


FAULT_AT = 1500


def _nan_once(k, measured):
    return np.array([np.nan, measured[1]]) if k == FAULT_AT else measured


def _spike_once(k, measured):
    return measured + np.array([5e-3, 0.0]) if k == FAULT_AT else measured


def _chattering_from(k, measured):
    """±60 urad alternating every step on both axes: no offset or slow term can follow it."""
    return measured + (60e-6 if k % 2 else -60e-6) if k >= FAULT_AT else measured


@pytest.mark.parametrize('fault, overrides, step, reason, then', [
    (_spike_once, {}, FAULT_AT + 1, 'parameters jumped by', 'pid'),
    (_chattering_from, {'guard.max_prediction_error_urad': 20.0}, FAULT_AT + 19,
     'above 20 urad for 20 steps', 'hold'),
], ids=['parameter_jump', 'prediction_error'])
def test_if_the_sensor_fails_then_the_guard_trips_at_the_step_its_rule_says(
        fault, overrides, step, reason, then):
    """A 5 mrad spike: the update after it moves G, B by 1100 % (> 200 %).
    60 urad of chatter against a 20 urad limit: after error_steps = 20 steps in a row.
    Nothing before the fault (the normal step-to-step change is under 0.02 %). After the
    spike the PID takes over at half gain, stable with 12 dB of margin on the
    last healthy model; the chatter's record fits no model on which a PID is stable: hold."""
    law = controller(**overrides)
    events = _faulty_loop(law, fault)
    assert [(k, code) for k, code, _ in events] == [(step, 'estimator_fallback')]
    assert reason in events[0][2]
    assert law.active == then
    if then == 'pid':
        assert "PID gains x 0.5, the largest 2^-k stable with 12 dB of gain margin on MVSTC's " \
               'last healthy model' in events[0][2]


@pytest.mark.parametrize('law_name', ['mvstc', 'pid', 'open_loop'])
def test_if_a_sample_is_not_finite_then_the_law_ignores_it_and_holds_its_input(law_name):
    """The cores defend themselves, whoever calls them: a NaN measurement (step 300; the
    open loop reads none) or an inf reference (step 301) is ignored — no array of the law's
    state changes (the estimate, the covariance, the PID's), the last input is held, one
    event — and the law goes on."""
    from pos_plant_sim.plant import StagePlant
    values = params_file_values([CONFIG / 'controller_pid.yaml',
                                 CONFIG / 'controller_mvstc.yaml'], 'controller',
                                PARAMETERS, {'control_law': law_name})
    law = make_control_law(values, TS)
    shape = Ellipse(600e-6, 600e-6, 1.0, 0.0)
    reference = np.column_stack(shape.sample(np.arange(801) * TS))
    held_steps = (301,) if law_name == 'open_loop' else (300, 301)   # it reads no sensor
    stage = StagePlant(plant(**NOISE_FREE))
    rows, events = [], []
    for k in range(800):
        measured = stage.outputs().measured_rad.copy()
        target = reference[k + 1]
        if k == 300:
            measured = np.array([np.nan, measured[1]])
        if k == 301:
            target = np.array([np.inf, target[1]])
        before = [a.copy() for a in getattr(law, 'state', ())]
        u, saturated, terms = law.update(target, measured)
        if k in held_steps:
            assert np.array_equal(u, rows[-1]) and not any(saturated), k
            assert np.all(np.isnan(terms))
            for old, new in zip(before, getattr(law, 'state', ()), strict=True):
                assert np.array_equal(old, new), k
        events += [(k, code) for code, _ in law.take_events()]
        rows.append(np.array(u))
        stage.advance(u)
    # One event, then at the 10th, 100th, ... ignored sample.
    assert events == [(held_steps[0], 'non_finite_sample')]
    assert law.defence.ignored == len(held_steps)
    assert np.all(np.isfinite(rows)) and np.ptp(np.array(rows)[302:]) > 0.1   # goes on


@pytest.mark.parametrize('compiled', [False, True], ids=['python_loop', 'compiled_loop'])
def test_if_the_input_saturates_for_long_then_the_guard_trips_after_saturated_steps(compiled):
    """A reference beyond the stage's reach (1500 urad > 5 V x 240.6 urad/V) from 10 ms on:
    MVSTC's demand stays beyond 5 V; with saturated_steps = 200 the guard hands over, with
    the shipped 1000 (0.1 s) not within the 50 ms."""
    def run(saturated_steps):
        law = controller(**{'guard.saturated_steps': saturated_steps})
        data = simulate(plant(**NOISE_FREE), law, Step('x', 1500e-6, 0.01), 0.05,
                        compiled=compiled)
        return law, data

    law, data = run(200)
    events = law.take_events()
    assert [code for code, _ in events] == ['estimator_fallback']
    assert 'input saturated for 200 steps' in events[0][1] and law.active == 'pid'
    # u(99) aims at r(100 Ts), the step: saturated from step 99 on.
    assert int(np.argmax(np.abs(data.u_v[:, 0]) == 5.0)) == 99
    law, _ = run(1000)
    assert not law.take_events() and law.active == 'mvstc'


def test_if_the_steady_state_gain_is_singular_then_the_step_is_finite_and_the_guard_acts():
    """B(1) = B0 + B1 + ... singular (the estimate's input blocks summing to zero): the
    steady-state input U_ss is then inf/NaN; no exception, the stage gets a finite input
    (the guard hands over at once: a non-finite demand)."""
    from pos_plant_sim.plant import StagePlant
    # A dead zone wider than any error: no update moves the crafted estimate.
    law = controller(**{'mvstc.dead_zone_urad': 1000.0})
    stage = StagePlant(plant(**NOISE_FREE))
    shape = Ellipse(600e-6, 600e-6, 1.0, 0.0)
    reference = np.column_stack(shape.sample(np.arange(401) * TS))
    events = []
    for k in range(400):
        if k == 200:
            theta = law.theta
            theta[6:8] = -theta[4:6]            # B1 = -B0, the further blocks 0: B(1) = 0
            theta[8:-1] = 0.0
        with np.errstate(divide='ignore', invalid='ignore'):
            u, _, _ = law.update(reference[k + 1], stage.outputs().measured_rad)
        assert np.all(np.isfinite(u)) and np.all(np.abs(u) <= 5.0), k
        events += [(k, code, text) for code, text in law.take_events()]
        stage.advance(u)
    assert events[0][:2] == (200, 'estimator_fallback') and 'non-finite' in events[0][2]
    # (then the standby candidate predicts the stage better than the crafted model: a switch)
    assert {code for _, code, _ in events[1:]} <= {'model_switch'}
