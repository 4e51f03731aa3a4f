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
(Kp ≥ 0, Ki, Kd, τ ≥ 0, and with ``notch`` the output notch's f_n, ζz, ζp) globally with
``scipy.optimize.differential_evolution`` over log-scaled gains: the feasible set is not
convex, and a grid misses its best corner.

**With a delay** (``delay_s`` D > 0: the drive up to D late, :mod:`pos_simulation.delay_margin`)
the margins are kept over the whole interval, not at its ends: Ms ≤ 2 and every pole inside
the unit circle at each delay of a grid over [0, D] (Ms every ``delay_step_s``, 5 µs; the
poles every µs) — a loop can be stable at 0 and at D and not in between (the y axis' search
found one unstable at 150 µs between two stable points). Between the grid's delays the loop
moves by at most |L(ω)| ω δ (δ the distance to the nearest grid delay); ``tune_pid.py``
then checks the full 2 × 2 loop's exact delay margin (scanned in 1 µs steps) ≥ D. The loop
gain at 1 Hz is the nominal loop's (no extra delay: a delay changes its phase, not its
size).
"""

from dataclasses import dataclass
from typing import Tuple

import control
import numpy as np
from scipy.optimize import NonlinearConstraint, differential_evolution

from pos_controller.pid import PidGains, notch_coefficients
from pos_simulation.delay_margin import closed_loop_radius
from pos_stage_model.model import (EQ27_PATHS_URAD, SecondOrderPath, path_zoh_delayed,
                                   split_delay)
from pos_stage_model.units import URAD

__all__ = ['LoopFigures', 'pid_response', 'loop_figures', 'coupled_pole_radius', 'pid_controller',
           'PAPER_GAINS', 'paper_gains', 'delayed_path_response', 'axis_delay_margin_s',
           'tune_axis', 'CIRCLE_FREQUENCY_HZ', 'MAX_PEAK_SENSITIVITY', 'frequency_grid',
           'delay_grid', 'NOTCHED_DESIGN', 'DELAY_TOLERANT_SCALE', 'scaled_gains',
           'delay_tolerant_gains']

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
    """C(e^{j2πfTs}) of the PID as implemented [V/rad] (complex), its notch included."""
    z_inv = np.exp(-2j * np.pi * np.asarray(frequency_hz) * sample_period_s)
    alpha = _alpha(gains, sample_period_s)
    response = (gains.kp_v_per_rad + gains.ki_v_per_rad_s * sample_period_s / (1 - z_inv)
                + gains.kd_v_s_per_rad * (1 - alpha) / sample_period_s * (1 - z_inv)
                / (1 - alpha * z_inv))
    if gains.notch_frequency_hz > 0.0:
        b0, b1, b2, a1, a2 = notch_coefficients(gains, sample_period_s)
        response = response * ((b0 + b1 * z_inv + b2 * z_inv**2)
                               / (1 + a1 * z_inv + a2 * z_inv**2))
    return response


def _pid_polynomials(gains: PidGains, ts: float) -> Tuple[np.ndarray, np.ndarray]:
    """(numerator, denominator) of C(z) in descending powers of z, notch included."""
    alpha = _alpha(gains, ts)
    rate = gains.kd_v_s_per_rad * (1 - alpha) / ts
    # Kp (z−1)(z−α) + Ki Ts z (z−α) + Kd (1−α)/Ts (z−1)², over (z−1)(z−α)
    denominator = np.array([1.0, -1.0 - alpha, alpha])
    numerator = (gains.kp_v_per_rad * denominator
                 + gains.ki_v_per_rad_s * ts * np.array([1.0, -alpha, 0.0])
                 + rate * np.array([1.0, -2.0, 1.0]))
    if gains.notch_frequency_hz > 0.0:
        b0, b1, b2, a1, a2 = notch_coefficients(gains, ts)
        numerator = np.convolve(numerator, [b0, b1, b2])
        denominator = np.convolve(denominator, [1.0, a1, a2])
    return numerator, denominator


def _pid_tf(gains: PidGains, ts: float) -> control.TransferFunction:
    """C(z) of the PID as implemented [V/rad] (python-control, discrete, period ts)."""
    numerator, denominator = _pid_polynomials(gains, ts)
    return control.tf(numerator, denominator, ts)


def _path_polynomials(path: SecondOrderPath, ts: float, delay_s: float
                      ) -> Tuple[np.ndarray, np.ndarray]:
    """(numerator, denominator) in descending powers of z of one path [its units] with its
    input ``delay_s`` late: the exact ZOH with the fractional hold
    (:func:`pos_stage_model.model.path_zoh_delayed`: x(k+1) = Ad x + b u(k) + b_late u(k−1),
    y = x₀) and the whole periods as z⁻ⁿ: ((z − a₁₁)(b₀ z + l₀) + a₀₁ (b₁ z + l₁)) /
    (det(zI − Ad) zⁿ⁺¹)."""
    periods, fraction_s = split_delay(delay_s, ts)
    ((a00, a01), (a10, a11)), (b0, b1), (l0, l1) = path_zoh_delayed(path, ts, fraction_s)
    numerator = np.polyadd(np.polymul([1.0, -a11], [b0, l0]), a01 * np.array([b1, l1]))
    denominator = np.concatenate([[1.0, -(a00 + a11), a00 * a11 - a01 * a10],
                                  np.zeros(periods + 1)])
    return numerator, denominator


def delayed_path_response(path: SecondOrderPath, frequency_hz, sample_period_s: float,
                          delay_s: float = 0.0) -> np.ndarray:
    """The exact-ZOH response of ``path`` with its input ``delay_s`` [s] late at
    ``frequency_hz`` [Hz] (complex, ``path``'s units; :func:`_path_polynomials`)."""
    numerator, denominator = _path_polynomials(path, sample_period_s, delay_s)
    z = np.exp(2j * np.pi * np.asarray(frequency_hz) * sample_period_s)
    return np.polyval(numerator, z) / np.polyval(denominator, z)


def _plant(path: SecondOrderPath) -> SecondOrderPath:
    """The path in rad/V (Eq. 27 is in µrad/V)."""
    return SecondOrderPath(path.gain * URAD, path.a1, path.a0)


def _radius(controller_polynomials, path_polynomials) -> float:
    """Largest closed-loop pole modulus of one axis, C = (num_C, den_C) on G = (num_G,
    den_G): the roots of the characteristic polynomial den_C den_G + num_C num_G."""
    num_c, den_c = controller_polynomials
    num_g, den_g = path_polynomials
    poles, zeros = np.convolve(den_c, den_g), np.convolve(num_c, num_g)
    characteristic = poles.copy()              # the numerator's degree is the lower one
    characteristic[len(poles) - len(zeros):] += zeros
    return float(np.max(np.abs(np.roots(characteristic))))


def _pole_radius(gains: PidGains, path: SecondOrderPath, sample_period_s: float,
                 delay_s: float = 0.0) -> float:
    """Largest closed-loop pole modulus of one axis, its drive ``delay_s`` late."""
    return _radius(_pid_polynomials(gains, sample_period_s),
                   _path_polynomials(_plant(path), sample_period_s, delay_s))


def delay_grid(delay_s: float, step_s: float) -> np.ndarray:
    """0 … ``delay_s`` [s] in equal steps no longer than ``step_s`` (just 0 if no delay)."""
    if delay_s <= 0.0:
        return np.zeros(1)
    return np.linspace(0.0, delay_s, int(np.ceil(delay_s / step_s - 1e-9)) + 1)


@dataclass(frozen=True)
class LoopFigures:
    """One axis's loop: |L| at the circle's frequency (no extra delay), and the largest Ms
    and closed-loop pole radius over the delays 0 … ``delay_s`` [s]."""

    loop_gain_at_circle: float
    peak_sensitivity: float
    pole_radius: float
    delay_s: float = 0.0

    @property
    def feasible(self) -> bool:
        return self.peak_sensitivity <= MAX_PEAK_SENSITIVITY and self.pole_radius < 1.0


MS_DELAY_STEP_S = 5e-6
"""Ms is checked at every 5 µs of the delay interval."""
RADIUS_DELAY_STEP_S = 1e-6
"""The poles at every 1 µs (the delay margins' resolution)."""


class _AxisLoop:
    """One axis's plant evaluated once for many gains: its response on the frequency grid at
    each delay Ms is checked at, its polynomials at each delay the poles are checked at."""

    def __init__(self, path: SecondOrderPath, sample_period_s: float, grid, delay_s: float,
                 ms_step_s: float, radius_step_s: float):
        plant = _plant(path)
        self.ts, self.grid, self.delay_s = sample_period_s, grid, delay_s
        self.responses = [delayed_path_response(plant, grid, sample_period_s, delay)
                          for delay in delay_grid(delay_s, ms_step_s)]
        self.polynomials = [_path_polynomials(plant, sample_period_s, delay)
                            for delay in delay_grid(delay_s, radius_step_s)]
        self.circle = delayed_path_response(plant, CIRCLE_FREQUENCY_HZ, sample_period_s)

    def figures(self, gains: PidGains) -> LoopFigures:
        controller = pid_response(gains, self.grid, self.ts)
        peak = max(float(np.max(np.abs(1 / (1 + controller * response))))
                   for response in self.responses)
        circle = pid_response(gains, CIRCLE_FREQUENCY_HZ, self.ts) * self.circle
        polynomials = _pid_polynomials(gains, self.ts)
        radius = max(_radius(polynomials, path) for path in self.polynomials)
        return LoopFigures(float(abs(circle)), peak, radius, self.delay_s)


def loop_figures(gains: PidGains, path: SecondOrderPath, sample_period_s: float,
                 grid=None, delay_s: float = 0.0, ms_step_s: float = MS_DELAY_STEP_S,
                 radius_step_s: float = RADIUS_DELAY_STEP_S) -> LoopFigures:
    """The criterion's figures of one axis's loop (see module docstring), the drive up to
    ``delay_s`` [s] late: Ms at every ``ms_step_s`` of [0, delay_s], the poles at every
    ``radius_step_s``."""
    grid = frequency_grid(sample_period_s) if grid is None else grid
    return _AxisLoop(path, sample_period_s, grid, delay_s, ms_step_s,
                     radius_step_s).figures(gains)


def axis_delay_margin_s(gains: PidGains, path: SecondOrderPath, sample_period_s: float,
                        max_delay_s: float = 1e-3, resolution_s: float = 1e-6) -> float:
    """One axis's delay margin [s] (the smallest extra drive delay at which its loop is not
    stable; inf if none up to ``max_delay_s``): scanned every ``resolution_s``, bisected to
    1 ns, as :func:`pos_simulation.delay_margin.delay_margin_s` does for the 2 × 2 loop."""
    def stable(delay):
        return _pole_radius(gains, path, sample_period_s, delay) < 1.0

    if not stable(0.0):
        return 0.0
    good, delay = 0.0, resolution_s
    while delay <= max_delay_s and stable(delay):
        good, delay = delay, delay + resolution_s
    if delay > max_delay_s:
        return float('inf')
    bad = delay
    while bad - good > 1e-9:
        middle = 0.5 * (good + bad)
        good, bad = (middle, bad) if stable(middle) else (good, middle)
    return bad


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
_NOTCH_BOUNDS = ((-6.0, 2.0),   # log10 Kd [V s/rad]: a notch lets the derivative act harder
                 (-3.0, -0.3),  # log10 ζz (the depth at f_n is ζz / ζp)
                 (0.0, 2.5),    # log10 (ζp / ζz)
                 (0.85, 1.15))  # f_n / the path's natural frequency


def _gains(x, sample_period_s: float, path: SecondOrderPath = None) -> PidGains:
    """The gains of a search vector: the PID's four, then (with ``path``) the notch's."""
    gains = PidGains(max(10.0 ** x[0] - 1e-3, 0.0), 10.0 ** x[1], 10.0 ** x[2],
                     x[3] * sample_period_s)
    if len(x) == 4:
        return gains
    zero = 10.0 ** x[4]
    return PidGains(gains.kp_v_per_rad, gains.ki_v_per_rad_s, gains.kd_v_s_per_rad,
                    gains.derivative_filter_s, x[6] * path.natural_frequency_hz, zero,
                    zero * 10.0 ** x[5])


def tune_axis(path: SecondOrderPath, sample_period_s: float, seed: int = 1,
              grid_points: int = 4000, delay_s: float = 0.0, notch: bool = False,
              maxiter: int = 300, popsize: int = 30) -> Tuple[PidGains, LoopFigures]:
    """The gains of one axis with the largest |L| at 1 Hz under Ms ≤ 2 and a stable loop
    for every extra drive delay in [0, ``delay_s``] [s] (module docstring); with ``notch``
    the output notch's f_n, ζz, ζp are searched too (Kd's range then reaches 100 V s/rad).

    ``differential_evolution`` (seeded) over log-scaled gains with the constraints as
    constraints (feasibility first); the grid of the search is coarser than the final
    check's, which :func:`loop_figures` makes on the full grid.
    """
    grid = frequency_grid(sample_period_s, grid_points)
    bounds = _BOUNDS if not notch else _BOUNDS[:2] + _NOTCH_BOUNDS[:1] + _BOUNDS[3:] \
        + _NOTCH_BOUNDS[1:]

    # The search checks the poles every 5 µs (as Ms); the result is checked every µs.
    loop = _AxisLoop(path, sample_period_s, grid, delay_s, MS_DELAY_STEP_S, MS_DELAY_STEP_S)
    last = {}

    def figures(x):    # the objective and the constraints ask for the same x in turn
        key = tuple(x)
        if key not in last:
            last.clear()
            last[key] = loop.figures(_gains(x, sample_period_s, path))
        return last[key]

    def objective(x):
        return -np.log10(figures(x).loop_gain_at_circle)

    def constraints(x):
        result = figures(x)
        return [result.peak_sensitivity, result.pole_radius]

    solution = differential_evolution(
        objective, bounds, seed=seed, tol=1e-8, maxiter=maxiter, popsize=popsize,
        polish=False,
        constraints=NonlinearConstraint(constraints, [-np.inf, -np.inf],
                                        [MAX_PEAK_SENSITIVITY * 0.995, 0.999]))
    gains = _gains(solution.x, sample_period_s, path)
    return gains, loop_figures(gains, path, sample_period_s, delay_s=delay_s)


NOTCHED_DESIGN = PidGains(0.0, 7.5e7, 10.0, 2.3e-4, 687.0, 0.02, 4.6)
"""A notched PID (both axes): the largest |L(1 Hz)| (2,872 on x) with Ms ≤ 2 at 0 and 100 µs
of delay, a seeded differential-evolution search over Ki, Kd, τ and the notch (f_n 687 Hz,
ζz 0.02, ζp 4.6); delay margin 271 µs. Too much sensor noise reaches the hysteretic stage
at this gain (circle_pid 5.8–7.2 µrad): :data:`DELAY_TOLERANT_SCALE` of it is the knee."""
DELAY_TOLERANT_SCALE = 0.1
"""The knee of the PID's trade-off (docs/latency.md; ``tools/delay_margins.py --pid``): the
largest delay margin whose circle error is within 10 % of the best candidate's."""


scaled_gains = PidGains.scaled
"""``scaled_gains(gains, scale)``: :meth:`PidGains.scaled` (the tuner's and tools' name)."""


def delay_tolerant_gains() -> PidGains:
    """The delay-tolerant PID of one axis (both alike): :data:`NOTCHED_DESIGN` ×
    :data:`DELAY_TOLERANT_SCALE`: Ki 7.5e6, Kd 1.0, the notch; 2 × 2 delay margin 645 µs."""
    return NOTCHED_DESIGN.scaled(DELAY_TOLERANT_SCALE)


def paths() -> Tuple[SecondOrderPath, SecondOrderPath]:
    """The diagonal paths of Eq. 27, x then y (µrad/V, as printed)."""
    return EQ27_PATHS_URAD['xx'], EQ27_PATHS_URAD['yy']
