"""The compiled kernels against the numpy references, bit for bit.

Law (PID, MVSTC under its guard), stack hysteresis (Bouc-Wen, Prandtl-Ishlinskii, none) and
stage (unloaded, antenna from the start), every pair of their values at least once, run 0.5 s
of the circle on the default stage with sensor noise, once through the reference laws and
once through the compiled loop (the plant is the one compiled stage in both): truth,
measurement and input are equal to the last bit. The guard's switches and retunes are checked
the same way; the plant's simulate() against stepping it from Python, and Bouc-Wen's closed
form against a fine numerical integration of its ODE. (The plant's step against its numpy
oracle: test_plant_oracles.py.)
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from harness import ROOT
from pos_common.param_spec import params_file_values
from pos_controller.kernels import CompiledSupervised, compiled_law
from pos_controller.laws import make_control_law
from pos_controller.parameters import PARAMETERS
from pos_experiment.simulation import compile_law, simulate
from pos_plant_sim.kernels import bouc_wen_state
from pos_plant_sim.plant import StagePlant, plant_config_from_file
from pos_trajectory.shapes import Ellipse

TS = 1e-4
CONFIG = ROOT / 'config'
CIRCLE = Ellipse(600e-6, 600e-6, 1.0, 0.0)


def _law(control_law: str, **overrides):
    files = [CONFIG / 'controller_pid.yaml']
    if control_law == 'mvstc':
        files.append(CONFIG / 'controller_mvstc.yaml')
    values = params_file_values(files, 'controller', PARAMETERS, overrides)
    return make_control_law(values, TS)


def _plant(seed=1, **overrides):
    return plant_config_from_file(CONFIG / 'plant.yaml', TS, seed=seed, overrides=overrides)


PAIRWISE = [('mvstc', 'bouc_wen', False), ('mvstc', 'prandtl_ishlinskii', True),
            ('mvstc', 'none', True), ('pid', 'bouc_wen', True),
            ('pid', 'prandtl_ishlinskii', False), ('pid', 'none', False)]
"""Law x hysteresis x stage, every pair of their values at least once (a pairwise design:
the law's kernel does not branch on the hysteresis model, nor the plant's on the law)."""


@pytest.mark.parametrize('control_law, model, loaded', PAIRWISE,
                         ids=[f'{law}-{model}-{"loaded" if loaded else "unloaded"}'
                              for law, model, loaded in PAIRWISE])
def test_if_the_loop_is_compiled_then_every_number_equals_the_reference(control_law, model,
                                                                       loaded):
    plant = _plant(hysteresis_model=model, antenna_load_at_s=0.0 if loaded else -1.0)
    reference = simulate(plant, _law(control_law), CIRCLE, 0.5, compiled=False)
    compiled = simulate(plant, _law(control_law), CIRCLE, 0.5)
    for name in ('truth_rad', 'measured_rad', 'u_v'):
        assert np.array_equal(getattr(compiled, name), getattr(reference, name)), name
    assert np.ptp(reference.u_v) > 0.1          # the loop moved the stage


def test_if_the_law_is_switched_and_retuned_then_the_compiled_law_follows_the_reference():
    config = _plant()
    reference, compiled = _law('mvstc'), compiled_law(_law('mvstc'))
    assert isinstance(compiled, CompiledSupervised)
    plants = StagePlant(config), StagePlant(config)
    changes = {1500: ('control_law', 'pid'), 2500: ('control_law', 'mvstc'),
               3000: ('mvstc.rho', 4.0), 3500: ('pid_x.ki_v_per_rad_s', 3e5)}
    values = params_file_values([CONFIG / 'controller_pid.yaml',
                                 CONFIG / 'controller_mvstc.yaml'], 'controller', PARAMETERS)
    reference_circle = np.column_stack(CIRCLE.sample(np.arange(4001) * TS))
    events = ([], [])
    for k in range(4000):
        if k in changes:
            name, value = changes[k]
            values = dict(values, **{name: value})
            for law in (reference, compiled):
                law.retune(values, [name])
        results = []
        for law, plant, log in zip((reference, compiled), plants, events, strict=True):
            out = plant.outputs()
            result = law.update(reference_circle[k + 1], out.measured_rad)
            plant.advance(result.u_v)
            log.extend(law.take_events())
            results.append(result)
        (u, saturated, terms), (u_compiled, saturated_compiled, terms_compiled) = results
        assert np.array_equal(u_compiled, u) and list(saturated_compiled) == list(saturated), k
        assert np.array_equal(terms_compiled, terms), k
        assert (compiled.source, compiled.health) == (reference.source, reference.health), k
        # What the node records every step: the compiled kernel's row and the reference's
        # through write_estimates, both equal to the reference's estimates() laid end to end.
        expected = reference.estimates()
        expected = np.concatenate([expected.parameters, expected.covariance_diagonal,
                                   [expected.covariance_trace], expected.prediction_error_rad])
        rows = np.full((2, len(expected)), np.nan)
        compiled.estimates_into(rows[0])
        reference.estimates_into(rows[1])
        assert np.array_equal(rows[0], expected) and np.array_equal(rows[1], expected), k
    assert events[0] == events[1] and [c for c, _ in events[0]] == ['law_switch'] * 2
    mine, theirs = compiled.estimates(), reference.estimates()
    for a, b in zip(mine, theirs, strict=True):
        assert np.array_equal(a, b)


@pytest.mark.parametrize('case', ['scheduled_pid', 'hold', 'model_switch'])
def test_if_the_guard_trips_in_the_compiled_loop_then_it_hands_over_as_the_reference(case):
    """The hand-over after the guard trips, and a model switch, in the compiled loop: the
    same events, the same law afterwards, and the same numbers to the last bit.
    scheduled_pid: a one-sample sensor delay the one-step predictor does not know (the
    PID scheduled on the record, the delay named); hold: the paper's Eq. 30 (no PID stable);
    model_switch: the antenna mounted at 0.1 s."""
    config, overrides, duration, codes, active = {
        'scheduled_pid': (_plant(sensor_delay_steps=1), {}, 0.25,
                          ['estimator_fallback', 'measurement_delay_suspected'], 'pid'),
        'hold': (_plant(), {'mvstc.initial_model': 'eq30_printed',
                            'mvstc.model_switching': False}, 0.2, ['estimator_fallback'],
                 'hold'),
        'model_switch': (_plant(antenna_load_at_s=0.1), {}, 0.3, ['model_switch'], 'mvstc'),
    }[case]
    reference = _law('mvstc', **overrides)
    expected = simulate(config, reference, CIRCLE, duration, compiled=False)
    compiled = compile_law(_law('mvstc', **overrides))
    actual = simulate(config, compiled, CIRCLE, duration)
    events = reference.take_events()
    assert [code for code, _ in events] == codes
    assert compiled.take_events() == events
    assert compiled.active == reference.active == active
    assert compiled.source == reference.source
    for name in ('truth_rad', 'measured_rad', 'u_v'):
        assert np.array_equal(getattr(actual, name), getattr(expected, name)), name


def _bouc_wen_integrated(w0, change, alpha, beta, gamma):
    s = math.copysign(1.0, change)

    def slope(_, w):
        return [s * alpha - (beta + gamma * s * np.sign(w[0])) * w[0]]
    solution = solve_ivp(slope, (0.0, abs(change)), [w0], rtol=1e-11, atol=1e-14,
                         max_step=abs(change) / 2000)
    return solution.y[0, -1]


@pytest.mark.parametrize('w0, change', [
    (0.0, 0.3), (0.0, -0.3), (0.05, 0.2),             # no crossing
    (-0.05, 0.4), (0.08, -0.5), (-0.01, 0.001),       # crossing zero (and not quite)
    (0.1, -0.02)])
def test_if_bouc_wen_moves_then_the_closed_form_equals_the_integrated_ode(w0, change):
    alpha, beta, gamma = 0.26, 2.0, 0.5
    assert bouc_wen_state(w0, change, alpha, beta, gamma) == pytest.approx(
        _bouc_wen_integrated(w0, change, alpha, beta, gamma), abs=1e-9)


def test_if_the_plant_simulates_in_one_block_then_it_is_stepping_it_from_python():
    """simulate() (one compiled loop, the run's noise reserved at once) and advance() step
    by step (noise refilled every 700 rows) give the same numbers bit for bit."""
    config = _plant(seed=3, sensor_delay_steps=2, vibration_noise_rms_urad=0.5)
    u = np.random.default_rng(4).uniform(-6.0, 6.0, (3000, 2))
    for measured in (False, True):
        stepped = StagePlant(config, noise_rows=700)
        expected = np.empty_like(u)
        for k, command in enumerate(u):
            out = stepped.outputs()
            expected[k] = out.measured_rad if measured else out.theta_rad
            stepped.advance(command)
        assert np.array_equal(StagePlant(config).simulate(u, measured=measured), expected)
