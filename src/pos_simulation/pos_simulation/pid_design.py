"""The independent-axis PID's loop on the exact ZOH of Eq. 27, and the search for its gains
(ROS-free).

The loop of one axis is L(z) = C(z) G(z), with G the exact ZOH of that axis's diagonal path
of Eq. 27 [rad/V] (the cross paths, 1.2–1.5 %, are left to the loop, as in the paper) and C
the discrete PID of :mod:`pos_controller.pid`, as implemented [V/rad]::

    C(z) = Kp + Ki Ts / (1 − z⁻¹) + Kd (1 − α) / Ts · (1 − z⁻¹) / (1 − α z⁻¹),  α = τ/(τ + Ts)

(the derivative acts on the measurement, which changes the reference path, not the loop).
The suite's criterion for a PID worth comparing with: the largest loop gain at the circle's
1 Hz, |L(e^{j2π·1Hz·Ts})|, under

- peak sensitivity Ms = max |1 / (1 + L)| ≤ 2 on a dense grid up to Nyquist (which gives a
  gain margin ≥ 6 dB and a phase margin ≥ 29°), and
- every closed-loop pole of the axis inside the unit circle,

and then the full 2×2 loop (both PIDs, all four paths) stable. :func:`tune_axis` searches
(Kp ≥ 0, Ki, Kd, τ ≥ 0) globally with ``scipy.optimize.differential_evolution`` over
log-scaled gains: the feasible set is not convex, and a grid misses its best corner.
"""

from dataclasses import dataclass
from typing import Tuple

import control
import numpy as np
from scipy.optimize import NonlinearConstraint, differential_evolution

from pos_controller.pid import PidGains
from pos_simulation.delay_margin import closed_loop_radius
from pos_stage_model.model import EQ27_PATHS_URAD, SecondOrderPath, path_zoh_coefficients
from pos_stage_model.response import path_response
from pos_stage_model.units import URAD

__all__ = ['LoopFigures', 'pid_response', 'loop_figures', 'coupled_pole_radius', 'pid_controller',
           'PAPER_GAINS', 'paper_gains',
           'tune_axis', 'CIRCLE_FREQUENCY_HZ', 'MAX_PEAK_SENSITIVITY', 'frequency_grid']

CIRCLE_FREQUENCY_HZ = 1.0
MAX_PEAK_SENSITIVITY = 2.0
PAPER_GAINS = (0.051, 20.56, 1e-5)
"""The paper's printed Kp, Ki, Kd (Section 5.3), units not stated."""
_PER_URAD = 1.0 / URAD
"""V/rad per V/µrad (1.0 / 1e-6 is 1e6 exactly in binary64, so the gains are unchanged)."""


def paper_gains() -> PidGains:
    """The printed gains read with the error in µrad (× 1e6 in V/rad), no derivative filter:
    the reading closest to the paper's µrad-based model (unstable on the exact plant, |L|
    far too large; ``make tune-pid`` prints its figures)."""
    kp, ki, kd = (gain * _PER_URAD for gain in PAPER_GAINS)
    return PidGains(kp, ki, kd, 0.0)


def frequency_grid(sample_period_s: float, points: int = 20000) -> np.ndarray:
    """Log-spaced frequencies from 0.1 Hz to Nyquist [Hz] (the Ms check's grid)."""
    return np.logspace(-1, np.log10(0.5 / sample_period_s), points)


def _alpha(gains: PidGains, sample_period_s: float) -> float:
    tau = gains.derivative_filter_s
    return tau / (tau + sample_period_s)


def pid_response(gains: PidGains, frequency_hz, sample_period_s: float) -> np.ndarray:
    """C(e^{j2πfTs}) of the PID as implemented [V/rad] (complex)."""
    z_inv = np.exp(-2j * np.pi * np.asarray(frequency_hz) * sample_period_s)
    alpha = _alpha(gains, sample_period_s)
    return (gains.kp_v_per_rad + gains.ki_v_per_rad_s * sample_period_s / (1 - z_inv)
            + gains.kd_v_s_per_rad * (1 - alpha) / sample_period_s * (1 - z_inv)
            / (1 - alpha * z_inv))


def _pid_tf(gains: PidGains, ts: float) -> control.TransferFunction:
    """C(z) of the PID as implemented [V/rad] (python-control, discrete, period ts)."""
    alpha = _alpha(gains, ts)
    z = control.tf([1, 0], [1], ts)
    return (gains.kp_v_per_rad + gains.ki_v_per_rad_s * ts * z / (z - 1)
            + gains.kd_v_s_per_rad * (1 - alpha) / ts * (z - 1) / (z - alpha))


def _plant(path: SecondOrderPath) -> SecondOrderPath:
    """The path in rad/V (Eq. 27 is in µrad/V)."""
    return SecondOrderPath(path.gain * URAD, path.a1, path.a0)


def _pole_radius(gains: PidGains, path: SecondOrderPath, sample_period_s: float) -> float:
    """Largest closed-loop pole modulus of one axis."""
    b, a = path_zoh_coefficients(_plant(path), sample_period_s)    # z⁻¹ ascending: ×z²
    loop = _pid_tf(gains, sample_period_s) * control.tf(b, a, sample_period_s)
    return float(np.max(np.abs(control.feedback(loop, 1).poles())))


@dataclass(frozen=True)
class LoopFigures:
    """One axis's loop: |L| at the circle's frequency, Ms on the grid, pole radius."""

    loop_gain_at_circle: float
    peak_sensitivity: float
    pole_radius: float

    @property
    def feasible(self) -> bool:
        return self.peak_sensitivity <= MAX_PEAK_SENSITIVITY and self.pole_radius < 1.0


def loop_figures(gains: PidGains, path: SecondOrderPath, sample_period_s: float,
                 grid=None) -> LoopFigures:
    """The criterion's figures of one axis's loop (see module docstring)."""
    grid = frequency_grid(sample_period_s) if grid is None else grid
    plant = _plant(path)
    loop = pid_response(gains, grid, sample_period_s) * path_response(plant, grid,
                                                                      sample_period_s)
    circle = (pid_response(gains, CIRCLE_FREQUENCY_HZ, sample_period_s)
              * path_response(plant, CIRCLE_FREQUENCY_HZ, sample_period_s))
    return LoopFigures(float(abs(circle)), float(np.max(np.abs(1 / (1 + loop)))),
                       _pole_radius(gains, path, sample_period_s))


def pid_controller(gains_x: PidGains, gains_y: PidGains,
                   sample_period_s: float) -> control.StateSpace:
    """Both axes' PIDs as one discrete 2 × 2 controller, error [rad] → u [V]."""
    ts = sample_period_s
    return control.append(*(control.tf2ss(_pid_tf(gains, ts)) for gains in (gains_x, gains_y)))


def coupled_pole_radius(gains_x: PidGains, gains_y: PidGains, sample_period_s: float,
                        delay_s: float = 0.0) -> float:
    """Spectral radius of the full 2×2 discrete loop: both PIDs on all four paths of
    Eq. 27's exact ZOH, the drive ``delay_s`` [s] late
    (:func:`pos_simulation.delay_margin.closed_loop_radius`)."""
    return closed_loop_radius(pid_controller(gains_x, gains_y, sample_period_s),
                              sample_period_s, delay_s)


_BOUNDS = ((-3.0, 6.0),     # log10 Kp [V/rad] (P small or off: Kp = 10^x − 10^-3 ≥ 0)
           (2.0, 9.0),      # log10 Ki [V/(rad s)]
           (-6.0, 1.0),     # log10 Kd [V s/rad]
           (0.0, 10.0))     # τ in samples (τ ≥ 0)


def _gains(x, sample_period_s: float) -> PidGains:
    return PidGains(max(10.0 ** x[0] - 1e-3, 0.0), 10.0 ** x[1], 10.0 ** x[2],
                    x[3] * sample_period_s)


def tune_axis(path: SecondOrderPath, sample_period_s: float, seed: int = 1,
              grid_points: int = 4000) -> Tuple[PidGains, LoopFigures]:
    """The gains of one axis with the largest |L| at 1 Hz under Ms ≤ 2 and a stable loop.

    ``differential_evolution`` (seeded) over log-scaled gains with the constraints as
    constraints (feasibility first); the grid of the search is coarser than the final
    check's, which :func:`loop_figures` makes on the full grid.
    """
    grid = frequency_grid(sample_period_s, grid_points)

    def figures(x):
        return loop_figures(_gains(x, sample_period_s), path, sample_period_s, grid)

    def objective(x):
        return -np.log10(figures(x).loop_gain_at_circle)

    def constraints(x):
        result = figures(x)
        return [result.peak_sensitivity, result.pole_radius]

    solution = differential_evolution(
        objective, _BOUNDS, seed=seed, tol=1e-8, maxiter=300, popsize=30, polish=False,
        constraints=NonlinearConstraint(constraints, [-np.inf, -np.inf],
                                        [MAX_PEAK_SENSITIVITY * 0.995, 0.999]))
    gains = _gains(solution.x, sample_period_s)
    return gains, loop_figures(gains, path, sample_period_s)


def paths() -> Tuple[SecondOrderPath, SecondOrderPath]:
    """The diagonal paths of Eq. 27, x then y (µrad/V, as printed)."""
    return EQ27_PATHS_URAD['xx'], EQ27_PATHS_URAD['yy']
