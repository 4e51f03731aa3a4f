"""The compiled loop against the step-by-step one, bit for bit, and the plant's kernels
against the numpy references.

Law (PID, MVSTC under its guard), stack hysteresis (Bouc-Wen, Prandtl-Ishlinskii, none) and
stage (unloaded, antenna from the start), every pair of their values at least once, run 0.5 s
of the circle on the default stage with sensor noise, once stepped from Python (what the
nodes do) and once in the compiled loop: truth, measurement and input are equal to the last
bit (the laws' arithmetic itself is checked against the paper's equations by
test_law_oracles.py, the plant's by test_plant_oracles.py). The guard's hand-over and the
live changes (double-buffered, landing at a step boundary) are checked the same way; the
plant's simulate() against stepping it from Python; a block of plant + MVSTC without the GIL;
and Bouc-Wen's closed form against a fine numerical integration of its ODE.
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from harness import ROOT
from pos_common.param_spec import params_file_values
from pos_controller.laws import make_control_law
from pos_controller.parameters import PARAMETERS
from pos_controller.safety import default_safety
from pos_simulation.simulation import simulate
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


def test_if_the_law_is_switched_and_retuned_then_each_change_lands_at_the_next_step():
    """Live changes between steps: the operator's law switches (events, bumpless) and
    retunes are written into the inactive slot of the double-buffered parameters and land
    at the start of the next step, recorded with that step; the run equals the compiled
    loop's run in blocks between the changes, bit for bit; the recording's per-step
    estimates are estimates() laid end to end."""
    from pos_simulation.loop_kernels import run_supervised
    config = _plant()
    laws = _law('mvstc'), _law('mvstc')
    changes = {1500: ('control_law', 'pid'), 2500: ('control_law', 'mvstc'),
               3000: ('mvstc.rho', 4.0), 3500: ('pid_x.ki_v_per_rad_s', 3e5)}
    values = params_file_values([CONFIG / 'controller_pid.yaml',
                                 CONFIG / 'controller_mvstc.yaml'], 'controller', PARAMETERS)
    circle = np.column_stack(CIRCLE.sample(np.arange(4001) * TS))
    stepped, plant = laws[0], StagePlant(config, noise_rows=700)   # refills mid-run
    u_stepped = np.empty((4000, 2))
    for k in range(4000):
        if k in changes:
            name, value = changes[k]
            values = dict(values, **{name: value})
            stepped.retune(values, [name])
            control = stepped.state.control[0]
            assert control['pending'] and control['landed_step'] == (-1 if k == 1500 else
                                                                     max(c for c in changes
                                                                         if c < k))
        result = stepped.update(circle[k + 1], plant.outputs().measured_rad)
        plant.advance(result.u_v)
        u_stepped[k] = result.u_v
        if k in changes:
            control = stepped.state.control[0]
            assert not control['pending'] and control['landed_step'] == k == control['step'] - 1
        expected = stepped.estimates()
        expected = np.concatenate([expected.parameters, expected.covariance_diagonal,
                                   [expected.covariance_trace], expected.prediction_error_rad])
        row = np.full(len(expected), np.nan)
        stepped.estimates_into(row)
        assert np.array_equal(row, expected), k
    live = stepped.state.params[stepped.state.control[0]['active']]
    assert live['rho'] == 4.0 and live['ki'][0] == 3e5
    assert [c for c, _ in stepped.take_events()] == ['law_switch'] * 2
    # The compiled loop, the same changes between its blocks.
    blocked = laws[1]
    plant = StagePlant(config)
    plant.reserve(4000)
    truth, measured, u = np.empty((4000, 2)), np.empty((4000, 2)), np.empty((4000, 2))
    values = params_file_values([CONFIG / 'controller_pid.yaml',
                                 CONFIG / 'controller_mvstc.yaml'], 'controller', PARAMETERS)
    done = 0
    safety = default_safety(blocked, TS)
    for end in (*sorted(changes), 4000):
        while done < end:
            done = run_supervised(done, end, circle, truth, measured, u, blocked.state,
                                  plant.state, safety)
            blocked.report()
        if end in changes:
            name, value = changes[end]
            values = dict(values, **{name: value})
            blocked.retune(values, [name])
    assert np.array_equal(u, u_stepped)
    assert [c for c, _ in blocked.take_events()] == ['law_switch'] * 2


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
    compiled = _law('mvstc', **overrides)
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


def test_if_a_block_runs_without_the_gil_then_a_change_requested_meanwhile_lands_at_a_step():
    """50,000 steps of plant + MVSTC in one compiled call on another thread, the GIL released:
    this thread runs meanwhile (it watches the kernel's step counter move, which it could
    not if the block held the GIL), requests a change of ρ mid-block, and the change lands
    at the start of a step inside the block, recorded with that step; the block's inputs
    equal a run that makes the same change at that step from Python."""
    import threading
    from pos_simulation.loop_kernels import run_supervised
    steps, config = 50_000, _plant()
    circle = np.column_stack(CIRCLE.sample(np.arange(steps + 1) * TS))
    values = params_file_values([CONFIG / 'controller_pid.yaml',
                                 CONFIG / 'controller_mvstc.yaml'], 'controller', PARAMETERS)
    changed = dict(values, **{'mvstc.rho': 4.0})

    def block(law):
        plant = StagePlant(config)
        plant.reserve(steps)
        arrays = np.empty((steps, 2)), np.empty((steps, 2)), np.empty((steps, 2))
        return arrays[2], threading.Thread(target=run_supervised, args=(
            0, steps, circle, *arrays, law.state, plant.state, default_safety(law, TS)))

    law = _law('mvstc')
    u, worker = block(law)
    control = law.state.control[0]
    worker.start()
    seen = 0
    while control['step'] < steps // 2 and worker.is_alive():
        seen += 0 < control['step'] < steps     # the block runs while this thread does
    law.retune(changed, ['mvstc.rho'])
    worker.join()
    landed = int(control['landed_step'])
    assert seen > 0 and steps // 2 <= landed < steps and not control['pending']
    assert control['step'] == steps
    # The same change made at that step from Python, the block cut there.
    again = _law('mvstc')
    plant = StagePlant(config)
    plant.reserve(steps)
    arrays = np.empty((steps, 2)), np.empty((steps, 2)), np.empty((steps, 2))
    u_again = arrays[2]
    safety = default_safety(again, TS)
    run_supervised(0, landed, circle, *arrays, again.state, plant.state, safety)
    again.retune(changed, ['mvstc.rho'])
    run_supervised(landed, steps, circle, *arrays, again.state, plant.state, safety)
    assert np.array_equal(u, u_again)
    assert again.state.control[0]['landed_step'] == landed
