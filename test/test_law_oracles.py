"""The compiled control laws against the oracles (test/oracles/laws.py: the paper's Eqs.
29–37 as matrices), one step at a time.

Each law and variant runs on the compiled plant over seeds 1–10; from the state recorded
before a step (every 50th, and every step at which MVSTC switched models, the guard tripped
or the operator switched laws), the oracle's next step — input, terms, Θ, P, prediction
error — equals the kernel's within 1e-9 × the largest |value| of each (a whole adaptive run
would amplify last-bit differences into different trajectories). The variants: the PID
alone; MVSTC explicit and implicit, both weightings, least squares and instrumental
variables, measurement delay 0 and 2, with and without the observer polynomial, a model
switch (the antenna mounted), the guard tripping to the PID (a sensor spike) and to the
hold (the paper's Eq. 30), the hand-back to MVSTC after the operator's PID.
"""

import numpy as np
import pytest

from harness import ROOT
from oracles import laws as oracle
from pos_common.param_spec import params_file_values
from pos_controller.laws import make_control_law
from pos_controller.parameters import PARAMETERS
from pos_simulation.simulation import simulate
from pos_plant_sim.parameters import PARAMETERS as PLANT_PARAMETERS
from pos_plant_sim.plant import plant_config
from pos_trajectory.shapes import Ellipse

TS = 1e-4
SEEDS = range(1, 11)
CIRCLE = Ellipse(600e-6, 600e-6, 1.0, 0.0)
EVERY = 20


def _close(actual, expected, what):
    actual, expected = np.asarray(actual, float), np.asarray(expected, float)
    scale = np.max(np.abs(actual)) if actual.size else 0.0
    np.testing.assert_allclose(actual, expected, rtol=0, atol=1e-9 * scale, err_msg=what)


class Checked:
    """A law stepped from Python whose steps are checked against the oracle."""

    def __init__(self, law, at=(), fault=None, marked=False):
        self.law, self.at, self.fault, self.marked = law, set(at), fault, marked
        self.k, self.checked, self.marked_checks, self.events = 0, 0, 0, []

    def update(self, reference, measured):
        law, k = self.law, self.k
        if self.fault is not None:
            measured = self.fault(k, np.array(measured, dtype=float))
        self.k += 1
        sampled = k % EVERY == 0 or k in self.at
        if not (sampled or self.marked):       # a switch or a trip: known after the step
            return law.update(reference, measured)
        before = type(law.state)(*(a.copy() for a in law.state))
        u, saturated, terms = law.update(reference, measured)
        counts = getattr(law, 'counts', None)
        marked = counts is not None and (counts['switched'] or counts['trip_reason'])
        if not (sampled or marked):
            return u, saturated, terms
        self.checked += 1
        self.marked_checks += bool(marked)
        if counts is None:
            p = oracle.live_parameters(oracle.read(before))
            settings = before.settings[0]
            axes = {f: before.axes[f] for f in before.axes.dtype.names}
            u_o, saturated_o, terms_o, _ = oracle.pid(axes, p, settings['ts'],
                                                      settings['u_limit'], reference, measured)
            terms_o = terms_o.T.ravel()
        else:
            learn = counts['updates'] > before.counts[0]['updates']
            u_o, saturated_o, terms_o, state = oracle.supervised_step(before, reference,
                                                                      measured, learn)
            for name in ('theta', 'covariance', 'prediction_error', 'standby_theta'):
                _close(getattr(law.state, name), state[name], f'{name} at step {k}')
            for name in ('candidate', 'fallen_back', 'switched'):
                assert counts[name] == state['counts'][name], (name, k)
        _close(u, u_o, f'u at step {k}')
        _close(terms, terms_o, f'terms at step {k}')
        assert list(saturated) == list(saturated_o), k
        return u, saturated, terms

    def __getattr__(self, name):
        return getattr(self.law, name)


def _values(control_law, overrides):
    files = [ROOT / 'config/controller_pid.yaml']
    if control_law == 'mvstc':
        files.append(ROOT / 'config/controller_mvstc.yaml')
    return params_file_values(files, 'controller', PARAMETERS, overrides)


def _spike(k, measured):
    return measured + np.array([5e-3, 0.0]) if k == 120 else measured


PAPER = {'mvstc.weighting': 'paper'}
VARIANTS = {
    'pid': ('pid', {}, {}, None, ['']),
    'explicit': ('mvstc', {}, {}, None, ['']),
    'observer': ('mvstc', {'mvstc.observer_pole': 0.6}, {}, None, ['']),
    'paper': ('mvstc', PAPER, {}, None, ['']),
    'implicit_least_squares': ('mvstc', {**PAPER, 'mvstc.form': 'implicit',
                                         'mvstc.model_switching': False,
                                         'mvstc.estimator': 'least_squares'}, {}, None, ['']),
    'delay_2': ('mvstc', {'mvstc.measurement_delay_steps': 2}, {'sensor_delay_steps': 2},
                None, ['']),
    'model_switch': ('mvstc', {}, {'antenna_load_at_s': 0.0}, None, ['model_switch']),
    'alternate_rho': ('mvstc', {'mvstc.alternate_rho': 3.0}, {'antenna_load_at_s': 0.0}, None,
                      ['model_switch']),
    'trip_to_pid': ('mvstc', {}, {}, _spike, ['estimator_fallback']),
    'trip_to_hold': ('mvstc', {'mvstc.initial_model': 'eq30_printed',
                               'mvstc.model_switching': False}, {}, None,
                     ['estimator_fallback']),
    'hand_back': ('mvstc', {}, {}, None, ['law_switch']),
}


@pytest.mark.parametrize('variant', list(VARIANTS))
def test_if_the_oracle_takes_a_recorded_state_then_its_next_step_is_the_kernels(variant):
    control_law, overrides, plant_overrides, fault, codes = VARIANTS[variant]
    switch_at = (60, 120) if variant == 'hand_back' else ()
    marked = codes != [''] and variant != 'hand_back'    # a step known only after it

    def on_step(k, running):
        if k in switch_at:
            running.law.select('pid' if k == switch_at[0] else 'mvstc')

    checked = marked_checks = 0
    values = _values(control_law, overrides)
    plant_values = params_file_values([ROOT / 'config/plant.yaml'], 'plant', PLANT_PARAMETERS,
                                      plant_overrides)
    for seed in SEEDS:
        law = Checked(make_control_law(values, TS), [k + 1 for k in switch_at] + list(switch_at),
                      fault, marked)
        simulate(plant_config(plant_values, TS, seed), law, CIRCLE, 0.015 if marked else 0.02,
                 on_step if switch_at else None)
        law.events += law.law.take_events()    # (and the model switch text, the hand-over's)
        assert {code for code, _ in law.events} >= set(codes) - {''}, (seed, law.events)
        checked += law.checked
        marked_checks += law.marked_checks
    assert checked >= 8 * len(SEEDS)
    assert marked_checks >= (len(SEEDS) if marked else 0)     # the switch, the trip
