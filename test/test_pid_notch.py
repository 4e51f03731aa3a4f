"""The PID's output notch (pos_controller.pid) against independent answers.

- Its coefficients are scipy's bilinear transform of the continuous notch at the prewarped
  rate (``scipy.signal.bilinear`` with fs = c / 2, c = ω / tan(ω Ts / 2)); its depth at f_n is
  ζz / ζp exactly and its DC gain 1.
- The compiled law with a notch is the numpy oracle of this file (the PID of
  test/oracles/laws.py, its output filtered by ``scipy.signal.lfilter``), step by step,
  saturation included; without one it is that oracle unfiltered, bit for bit.
- pid_design's model of the law (C(z), notch included) is the law's own impulse response.
"""

import math

import control
import numpy as np
import pytest
from scipy import signal

from oracles.laws import pid as pid_oracle
from pos_common.errors import ConfigError
from pos_controller.pid import PID_AXIS, IndependentPid, PidGains, notch_coefficients
from pos_simulation.pid_design import _pid_tf, pid_response

TS = 1e-4
NOTCHED = PidGains(0.0, 7.5e7, 10.0, 2.3e-4, 687.0, 0.02, 4.6)
"""The prototype's notched x-axis PID (docs/latency.md)."""


@pytest.mark.parametrize('frequency_hz, zero, pole', [(687.0, 0.02, 4.6), (100.0, 0.0, 0.5),
                                                      (4000.0, 0.1, 0.2)])
def test_if_the_notch_is_discretised_then_it_is_scipys_prewarped_bilinear_transform(
        frequency_hz, zero, pole):
    gains = PidGains(0.0, 1.0, 0.0, 0.0, frequency_hz, zero, pole)
    b0, b1, b2, a1, a2 = notch_coefficients(gains, TS)
    omega = 2 * math.pi * frequency_hz
    fs = omega / math.tan(omega * TS / 2) / 2
    b, a = signal.bilinear([1, 2 * zero * omega, omega**2], [1, 2 * pole * omega, omega**2], fs)
    np.testing.assert_allclose([b0, b1, b2], b / a[0], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose([1, a1, a2], a / a[0], rtol=1e-12, atol=1e-15)
    _, at_notch = signal.freqz([b0, b1, b2], [1, a1, a2], [frequency_hz], fs=1 / TS)
    assert abs(at_notch[0]) == pytest.approx(zero / pole, rel=1e-9, abs=1e-12)
    assert (b0 + b1 + b2) / (1 + a1 + a2) == pytest.approx(1.0, rel=1e-12)


def test_if_there_is_no_notch_then_the_coefficients_are_the_identity():
    assert notch_coefficients(PidGains(0.0, 1.0, 0.0, 0.0), TS) == (1.0, 0.0, 0.0, 0.0, 0.0)


def test_if_the_notch_is_at_or_above_nyquist_then_the_law_refuses_it_by_name():
    with pytest.raises(ConfigError, match=r'notch_frequency_hz = 5000\.0: must be below the '
                                          r'Nyquist frequency 5000 Hz'):
        IndependentPid(PidGains(0.0, 1.0, 0.0, 0.0, 5000.0, 0.02, 1.0),
                       PidGains(0.0, 1.0, 0.0, 0.0), TS)


def _oracle_run(gains, reference, measured, u_limit):
    """The numpy oracle: the PID of test/oracles/laws.py stepped, then its unclipped output
    v through the notch (scipy's lfilter), then the limit. Returns u (steps, 2)."""
    axes = np.zeros(2, PID_AXIS)
    record = {'kp': np.array([g.kp_v_per_rad for g in gains]),
              'ki': np.array([g.ki_v_per_rad_s for g in gains]),
              'kd': np.array([g.kd_v_s_per_rad for g in gains]),
              'alpha': np.array([g.derivative_filter_s / (g.derivative_filter_s + TS)
                                 for g in gains])}
    demands = []
    for r, y in zip(reference, measured, strict=True):
        _, _, terms, others = pid_oracle(axes, record, TS, u_limit, r, y)
        axes['integral'], axes['derivative'] = terms[1], terms[2]
        axes['previous'], axes['has_previous'] = y, True
        demands.append(others + terms[1])
    demands = np.array(demands)
    filtered = np.column_stack([
        signal.lfilter(*_biquad(g), demands[:, axis]) if g.notch_frequency_hz > 0
        else demands[:, axis] for axis, g in enumerate(gains)])
    return np.clip(filtered, -u_limit, u_limit)


def _biquad(gains):
    b0, b1, b2, a1, a2 = notch_coefficients(gains, TS)
    return [b0, b1, b2], [1.0, a1, a2]


def _law_run(gains, reference, measured, u_limit):
    law = IndependentPid(*gains, TS, u_limit)
    return np.array([law.update(r, y)[0].copy()
                     for r, y in zip(reference, measured, strict=True)])


def _signals(seed, steps=3000, size_rad=2e-6):
    rng = np.random.default_rng(seed)
    reference = np.cumsum(rng.normal(0, size_rad, (steps, 2)), axis=0)
    measured = reference + rng.normal(0, size_rad, (steps, 2))
    return reference, measured


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_if_the_pid_has_a_notch_then_its_steps_are_the_oracles_filtered_output(seed):
    """x notched, y not; inputs small enough that nothing saturates (checked)."""
    gains = (NOTCHED, PidGains(0.0, 2.21e7, 1.19, 0.0))
    reference, measured = _signals(seed)
    expected = _oracle_run(gains, reference, measured, 1e3)
    assert np.max(np.abs(expected)) < 1e3 and np.max(np.abs(expected[:, 0])) > 1.0
    np.testing.assert_allclose(_law_run(gains, reference, measured, 1e3), expected,
                               rtol=1e-9, atol=1e-9 * np.max(np.abs(expected)))


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_if_the_pid_has_no_notch_then_it_is_the_oracle_bit_for_bit_near_rounding(seed):
    gains = (PidGains(0.0, 2.10e7, 1.13, 0.0), PidGains(1e4, 2.21e7, 1.19, 1e-4))
    reference, measured = _signals(seed)
    expected = _oracle_run(gains, reference, measured, 5.0)
    np.testing.assert_allclose(_law_run(gains, reference, measured, 5.0), expected,
                               rtol=1e-12, atol=1e-15)


def test_if_the_notched_pid_saturates_then_the_output_is_limited_and_recovers():
    """Both axes driven to ±u_limit and back: the clamped integrator (on v) and the limit on
    the notch's output w, as the oracle does it."""
    gains = (NOTCHED, NOTCHED)
    steps = 2000
    reference = np.zeros((steps, 2))
    reference[200:1000] = [2e-3, -2e-3]
    reference[1000:] = [-2e-3, 2e-3]
    measured = np.zeros((steps, 2))
    expected = _oracle_run(gains, reference, measured, 5.0)
    actual = _law_run(gains, reference, measured, 5.0)
    # The clamped v sits at the limit; w = N(v) reaches it within rounding (DC gain 1).
    assert 5.0 - 1e-9 < np.max(np.abs(actual[900:1000])) <= 5.0
    # The error reverses at step 1000: the output leaves the limit at once (no wind-up).
    assert actual[1002, 0] < 4.9 and actual[1002, 1] > -4.9
    np.testing.assert_allclose(actual, expected, rtol=1e-9, atol=1e-9)


def test_if_pid_design_models_the_notched_law_then_it_is_the_laws_impulse_response():
    """r = 0, y an impulse of 1 nrad: u = −C(z) y, so the law's steps are −1e-9 × the impulse
    response of pid_design's C(z) (python-control), and its frequency response that C."""
    gains = (NOTCHED, NOTCHED)
    steps = 400
    # The law's first step has no previous measurement (no derivative kick): start at k = 1.
    measured = np.zeros((steps + 1, 2))
    measured[1] = 1e-9
    actual = _law_run(gains, np.zeros((steps + 1, 2)), measured, 1e3)[1:, 0]
    pulse = np.zeros(steps)
    pulse[0] = 1.0
    response = control.forced_response(_pid_tf(NOTCHED, TS), T=np.arange(steps) * TS,
                                       U=pulse)
    np.testing.assert_allclose(actual, -1e-9 * response.outputs, rtol=1e-9,
                               atol=1e-9 * np.max(np.abs(actual)))
    frequencies = np.array([1.0, 100.0, 687.0, 2000.0])
    np.testing.assert_allclose(
        pid_response(NOTCHED, frequencies, TS),
        control.frequency_response(_pid_tf(NOTCHED, TS), 2 * np.pi * frequencies).complex,
        rtol=1e-9)


def test_if_a_notch_is_set_while_running_then_the_next_step_filters_and_the_values_round_trip():
    """The notch's parameters are live (retune): written into the pending slot, taken at the
    next step; PidGains ↔ the parameters ``pid_<axis>.notch_*`` both ways."""
    from pos_controller.parameters import PARAMETERS
    values = dict(PARAMETERS.defaults(), control_law='pid')
    assert PidGains.from_values(values, 'x').notch_frequency_hz == 0.0     # off by default
    law = IndependentPid(PidGains.from_values(values, 'x'), PidGains.from_values(values, 'y'),
                         TS)
    law.update(np.zeros(2), np.zeros(2))
    values.update(NOTCHED.parameter_values('x'))
    assert PidGains.from_values(values, 'x') == NOTCHED
    law.retune(values, list(NOTCHED.parameter_values('x')))
    u, _, terms = law.update(np.full(2, 1e-6), np.zeros(2))
    b0 = notch_coefficients(NOTCHED, TS)[0]
    # x: the notch's first output from zero states, b0 v; y: the PID as it was, u = v.
    assert law.state.params[1]['notch'][0] == 1 and law.state.params[1]['notch'][1] == 0
    assert 0.0 < b0 < 0.5
    assert u[0] == pytest.approx(b0 * sum(terms[0:3]), rel=1e-12)
    assert u[1] == pytest.approx(sum(terms[3:6]), rel=1e-15)
    assert law.state.axes[1]['notch_1'] == 0.0
