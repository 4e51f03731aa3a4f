"""The PID tuner with a drive delay (pos_simulation.pid_design) against python-control.

The tuner keeps Ms ≤ 2 and a stable loop over the whole delay interval [0, D]: its figures
are checked against the loop built here independently (python-control: the axis' path of
Eq. 27 with its input late, discretised here by scipy's expm; the PID written out as a
transfer function, the notch from ``scipy.signal.bilinear``), at every µs of the interval;
a short seeded search with a delay gives a loop that passes that check, and its exact delay
margin is beyond D.
"""

import math

import control
import numpy as np
import pytest
from scipy import signal
from scipy.linalg import expm

from pos_controller.pid import PidGains
from pos_simulation import pid_design
from pos_stage_model.model import EQ27_PATHS_URAD
from pos_stage_model.units import URAD

TS = 1e-4
NOTCHED = PidGains(0.0, 7.5e7, 10.0, 2.3e-4, 687.0, 0.02, 4.6)


def _controller(gains: PidGains) -> control.TransferFunction:
    """C(z) of the law as written in pos_controller.pid's docstring, the notch by scipy."""
    z = control.tf([1, 0], [1], TS)
    alpha = gains.derivative_filter_s / (gains.derivative_filter_s + TS)
    pid = (gains.kp_v_per_rad + gains.ki_v_per_rad_s * TS * z / (z - 1)
           + gains.kd_v_s_per_rad * (1 - alpha) / TS * (z - 1) / (z - alpha))
    if gains.notch_frequency_hz == 0:
        return pid
    omega = 2 * math.pi * gains.notch_frequency_hz
    b, a = signal.bilinear([1, 2 * gains.notch_zero_damping * omega, omega**2],
                           [1, 2 * gains.notch_pole_damping * omega, omega**2],
                           omega / math.tan(omega * TS / 2) / 2)
    return pid * control.tf(b, a, TS)


def _delayed_path(path_name: str, delay_s: float) -> control.StateSpace:
    """Eq. 27's path [rad/V] with its input ``delay_s`` late, discretised by hand: x(k+1) =
    e^{A Ts} x + Γ(Ts − τ) u(k) + e^{A (Ts − τ)} Γ(τ) u(k − 1), Γ(t) = ∫₀ᵗ e^{Aσ} dσ B
    (scipy's expm of the augmented matrix), then n whole periods as z⁻ⁿ."""
    path = EQ27_PATHS_URAD[path_name]
    a = np.array([[0.0, 1.0], [-path.a0, -path.a1]])
    b = np.array([[0.0], [path.gain * URAD]])
    periods = int(np.floor(delay_s / TS + 1e-9))
    fraction = delay_s - periods * TS

    def hold(t):
        block = expm(np.block([[a, b], [np.zeros((1, 3))]]) * t)
        return block[:2, :2], block[:2, 2:]

    ad, _ = hold(TS)
    now_a, now_b = hold(TS - fraction)
    late = now_a @ hold(fraction)[1]
    system = control.ss(np.block([[ad, late], [np.zeros((1, 3))]]),
                        np.vstack([now_b, [[1.0]]]), [[1.0, 0.0, 0.0]], 0, TS)
    return system * control.tf([1], [1] + [0] * periods, TS) if periods else system


def _axis_loop(gains: PidGains, path_name: str, delay_s: float):
    return _controller(gains) * _delayed_path(path_name, delay_s)


def _independent(gains: PidGains, path_name: str, delay_s: float, grid):
    """(largest Ms on ``grid`` [Hz], largest pole radius) over every µs of [0, delay_s]."""
    peak = radius = 0.0
    for delay in np.linspace(0.0, delay_s, int(round(delay_s / 1e-6)) + 1):
        loop = _axis_loop(gains, path_name, delay)
        response = control.frequency_response(loop, 2 * np.pi * grid).complex
        peak = max(peak, float(np.max(np.abs(1 / (1 + response)))))
        radius = max(radius, float(np.max(np.abs(control.feedback(loop, 1).poles()))))
    return peak, radius


@pytest.mark.parametrize('gains, path, delay_s', [
    (NOTCHED, 'xx', 1e-4), (PidGains(0.0, 2.10e7, 1.13, 0.0), 'xx', 5e-5),
    (PidGains(0.0255, 1.10e6, 0.177, 0.0), 'yy', 1.5e-4)], ids=['notched', 'shipped', 'slow'])
def test_if_the_loop_has_a_delay_interval_then_its_figures_are_python_controls_worst(
        gains, path, delay_s):
    """pid_design checks Ms every 5 µs and the poles every µs; python-control every µs.
    Between Ms's grid delays Ms moves by less than 1 % here (the interval is sampled
    finely enough); the poles agree to rounding."""
    grid = pid_design.frequency_grid(TS, 2000)
    figures = pid_design.loop_figures(gains, EQ27_PATHS_URAD[path], TS, grid, delay_s)
    peak, radius = _independent(gains, path, delay_s, grid)
    assert figures.peak_sensitivity == pytest.approx(peak, rel=0.01)
    assert figures.peak_sensitivity <= peak * (1 + 1e-6)
    assert figures.pole_radius == pytest.approx(radius, rel=1e-7)


def test_if_the_shipped_pid_is_checked_over_a_period_then_it_is_not_feasible():
    """80 µs margin: over [0, 100 µs] the tuner's check must fail (Ms, then the poles)."""
    figures = pid_design.loop_figures(PidGains(0.0, 2.10e7, 1.13, 0.0), EQ27_PATHS_URAD['xx'],
                                      TS, pid_design.frequency_grid(TS, 2000), 1e-4)
    assert not figures.feasible and figures.pole_radius > 1.0


def test_if_the_tuner_is_given_a_delay_then_its_loop_keeps_the_margins_over_the_interval():
    """A short seeded search (no notch) for 60 µs: the result's Ms ≤ 2 and poles inside the
    unit circle at every µs of [0, 60 µs] by python-control, and its exact axis delay
    margin beyond 60 µs; without the delay the same search would take the shipped 80 µs
    PID's region (|L| about 800), with it |L(1 Hz)| must drop."""
    path = EQ27_PATHS_URAD['xx']
    gains, figures = pid_design.tune_axis(path, TS, delay_s=6e-5, grid_points=1000,
                                          maxiter=25, popsize=8)
    assert figures.feasible and figures.delay_s == 6e-5
    peak, radius = _independent(gains, 'xx', 6e-5, pid_design.frequency_grid(TS, 4000))
    assert peak <= 2.0 * 1.005 and radius < 1.0
    assert pid_design.axis_delay_margin_s(gains, path, TS) > 6e-5
    assert 20.0 < figures.loop_gain_at_circle < 804.0
