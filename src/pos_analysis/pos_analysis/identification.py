"""Identification of the stage from an open-loop recording: the four paths in Eq. 27's form.

Each output axis i is fitted on its own (output error, not equation error: the sensors' noise
is added to the tilt, so an output-error fit is consistent where an ARX fit is biased)::

    ŷ_i(k) = G_ix(q) u_x(k) + G_iy(q) u_y(k) + c_i

with G_ij the exact zero-order hold of ``K ωn² / (s² + 2ζωn s + ωn²)`` (DC gain K [rad/V],
natural frequency ωn, damping ratio ζ) whose input is ``d`` late (whole samples and a
fraction, :func:`pos_stage_model.model.delayed_path_coefficients`; one delay per output, the
sensor's), and c_i the sensor's offset. The stage starts at rest. The parameters minimise
Σ (y_i − ŷ_i)² (``scipy.optimize.least_squares``), started from

- the empirical transfer function (:func:`pos_analysis.metrics.frequency_responses`): its
  peak for ωn, its low-frequency magnitude for K, its half-power width for ζ — biased at the
  resonance when the sweep crosses it faster than the mode builds up (the shipped chirp
  crosses the 11 Hz-wide 710 Hz mode in about 5 ms against a build-up time of about 28 ms),
  which is why it only starts the fit;
- then a scan of ωn over ±10 % and of whole-sample delays 0–3, with the gains solved
  linearly at each point (the output is linear in K and c), so the lightly damped mode's
  narrow valley of the cost is entered from its floor.

The 95 % intervals are ±1.96 standard errors from the estimator's covariance: the larger of
σ²(JᵀJ)⁻¹ (white residuals) and a sandwich with the Newey-West estimate of the scores'
covariance (:data:`COVARIANCE_LAGS`), which widens when a model error correlates the
residuals (hysteresis) (:func:`_standard_errors`).

A recording is refused (:class:`IdentificationError`, one line naming what is missing) when a
control law closed the loop (its drive is correlated with the noise), when an input carries
no drive, when a path's resonance is outside the band its input excites, or when the record is
too short to hold the mode's decay.
"""

import math
from typing import Dict, Optional, Sequence, Tuple

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import lfilter

from pos_analysis.metrics import FrequencyResponse, excited_segments, frequency_responses
from pos_analysis.errors import IdentificationError
from pos_stage_model.model import PATHS, delayed_path_coefficients
from pos_stage_model.model_file import PATH_FIELDS, ModelPath
from pos_stage_model.units import URAD

__all__ = ['IdentificationError', 'identify_paths', 'path_response',
           'COVARIANCE_LAGS', 'EXCITED_FRACTION', 'MIN_DECAYS']

COVARIANCE_LAGS = 40
"""Lags [steps] of the residuals' autocovariance the intervals allow for (4 ms: the
correlation a model error leaves, e.g. the hysteresis' harmonics of the sweep)."""
EXCITED_FRACTION = 0.01
"""A frequency counts as excited where the drive's spectrum is at least this fraction of its
peak (the same 1 % the frequency-response metric keeps)."""
MIN_DECAYS = 3.0
"""The record of each input must last this many time constants 1/(ζωn) of its direct path."""
_Z95 = 1.959963984540054
_MAX_DELAY_STEPS = 3
_SCAN = np.linspace(0.9, 1.1, 41)
"""The factors each mode's starting frequency is scanned over (±10 %, 0.5 % apart)."""


def path_response(gain_rad_per_v: float, frequency_hz: float, damping: float, delay_s: float,
                  u_v: np.ndarray, sample_period_s: float) -> np.ndarray:
    """The tilt [rad] of one path from rest, ``u_v`` [V] applied over each step (θ(k) from
    u(k − 1) and before; the exact ZOH, the input ``delay_s`` late)."""
    unit = ModelPath(1.0, frequency_hz, damping).second_order_path(gain_scale=1.0)
    b, a = delayed_path_coefficients(unit, sample_period_s, delay_s)
    return gain_rad_per_v * lfilter(np.concatenate([[0.0], b]), a, u_v)


def _drive_band(u: np.ndarray, sample_period_s: float) -> Tuple[float, float]:
    """The lowest and highest frequency [Hz] at which ``u``'s spectrum is at least
    EXCITED_FRACTION of its peak (DC left out)."""
    frequency = np.fft.rfftfreq(len(u), sample_period_s)[1:]
    magnitude = np.abs(np.fft.rfft(u - np.mean(u)))[1:]
    excited = frequency[magnitude >= EXCITED_FRACTION * magnitude.max()]
    return float(excited.min()), float(excited.max())


def _start(estimate: FrequencyResponse, band: Tuple[float, float]
           ) -> Tuple[Tuple[float, float, float], bool]:
    """((K [rad/V], fn [Hz], ζ) read off the empirical transfer function, whether its peak is
    passed: the response falls to half the peak's magnitude above it, inside the band)."""
    f, g = estimate.frequency_hz, estimate.response
    inside = (f >= band[0]) & (f <= band[1])
    f, g = f[inside], g[inside]
    magnitude = np.abs(g)
    peak = int(np.argmax(magnitude))
    fn = float(f[peak])
    passed = bool(np.any(magnitude[peak:] < 0.5 * magnitude[peak]))
    half = np.flatnonzero(magnitude >= magnitude[peak] / math.sqrt(2))
    width = float(f[half.max()] - f[half.min()]) if half.size > 1 else 0.02 * fn
    damping = min(max(width / (2 * fn), 1e-3), 0.5)
    low = f <= f[0] + 0.1 * (fn - f[0])
    # The low-frequency gain, the second-order roll-up taken out: K = |G| |1 − (f/fn)²|.
    gain = float(np.median(np.real(g[low]) * (1 - (f[low] / fn)**2)))
    return (gain, fn, damping), passed


def _columns(params: Sequence[float], u_v: np.ndarray, ts: float) -> np.ndarray:
    """The two paths' unit-gain responses (2, N) for (fn_x, ζ_x, fn_y, ζ_y, delay [steps])."""
    fx, zx, fy, zy, delay_steps = params
    delay = delay_steps * ts
    columns = np.empty((2, len(u_v)))
    columns[0] = path_response(1.0, fx, zx, delay, u_v[:, 0], ts)
    columns[1] = path_response(1.0, fy, zy, delay, u_v[:, 1], ts)
    return columns


def _linear_gains(columns: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(K_x, K_y, c) minimising ‖y − K_x col_x − K_y col_y − c‖: the normal equations of the
    three (the output is linear in them)."""
    sums = columns.sum(axis=1)
    gram = np.empty((3, 3))
    gram[:2, :2] = columns @ columns.T
    gram[:2, 2] = gram[2, :2] = sums
    gram[2, 2] = len(y)
    return np.linalg.solve(gram, np.append(columns @ y, y.sum()))


def _residual(nonlinear: Sequence[float], u_v: np.ndarray, y: np.ndarray,
              ts: float) -> np.ndarray:
    """y − ŷ with the gains and the offset solved for (variable projection)."""
    columns = _columns(nonlinear, u_v, ts)
    kx, ky, c = _linear_gains(columns, y)
    return y - (kx * columns[0] + ky * columns[1] + c)


def _full_jacobian(nonlinear: np.ndarray, gains: np.ndarray, u_v: np.ndarray,
                   ts: float) -> np.ndarray:
    """∂(y − ŷ)/∂(K_x, fn_x, ζ_x, K_y, fn_y, ζ_y, delay, c) at the solution: the gains' and the
    offset's columns exact, the others by central differences."""
    columns = _columns(nonlinear, u_v, ts)

    def model(q):
        cols = _columns(q, u_v, ts)
        return gains[0] * cols[0] + gains[1] * cols[1]

    derivative = []
    for index in range(len(nonlinear)):
        step = 1e-6 * max(abs(nonlinear[index]), 1e-3)
        up, down = nonlinear.copy(), nonlinear.copy()
        up[index] += step
        # One-sided where the parameter sits on its bound (a delay of 0).
        down[index] = max(down[index] - step, 0.0)
        derivative.append(-(model(up) - model(down)) / (up[index] - down[index]))
    fx, zx, fy, zy, delay = derivative
    return np.column_stack([-columns[0], fx, zx, -columns[1], fy, zy, delay,
                            -np.ones(columns.shape[1])])


def _fit_output(out: int, u_v: np.ndarray, y: np.ndarray, ts: float,
                starts: Dict[str, Tuple[float, float, float]]) -> Dict[str, ModelPath]:
    """Both paths into output ``out`` ('x' 0, 'y' 1)."""
    axis = 'xy'[out]
    names = (axis + 'x', axis + 'y')
    (_, fx, zx), (_, fy, zy) = starts[names[0]], starts[names[1]]     # K: solved linearly
    scale = max(float(np.std(y)), 1e-30)          # residuals in units of the output's spread
    yn = y / scale

    def cost(q):
        r = _residual(q, u_v, yn, ts)
        return float(r @ r)

    def scan(q):
        # Each mode's narrow valley of the cost entered from its floor: its ωn scanned with
        # the other path's held, the gains solved at each point.
        for which in (0, 1):
            trials = []
            for factor in _SCAN:
                trial = list(q)
                trial[2 * which] *= factor
                trials.append((cost(trial), trial))
            q = min(trials)[1]
        return q

    q = scan([fx, zx, fy, zy, 0.0])
    delays = [(cost(q[:4] + [float(n)]), n) for n in range(_MAX_DELAY_STEPS + 1)]
    delay_steps = min(delays)[1]
    if delay_steps:
        q = scan(q[:4] + [float(delay_steps)])
    fx, zx, fy, zy, _ = q
    lower = [0.5 * fx, 1e-4, 0.5 * fy, 1e-4, 0.0]
    upper = [2.0 * fx, 2.0, 2.0 * fy, 2.0, _MAX_DELAY_STEPS + 1.0]
    start = np.clip(np.array(q, dtype=float), np.array(lower) + 1e-9, np.array(upper) - 1e-9)
    result = least_squares(_residual, start, bounds=(lower, upper), x_scale='jac',
                           args=(u_v, yn, ts), xtol=1e-12, ftol=1e-12, gtol=1e-12,
                           max_nfev=100)
    nonlinear = result.x
    gains = _linear_gains(_columns(nonlinear, u_v, ts), yn)
    r = _residual(nonlinear, u_v, yn, ts)
    sigma = _standard_errors(_full_jacobian(nonlinear, gains, u_v, ts), r)
    whole = round(nonlinear[4])
    if abs(nonlinear[4] - whole) <= _Z95 * sigma[6]:
        # A delay not told apart from a whole number of samples is taken as that number (a
        # sensor's delay in samples; the default stage has none): the other parameters are
        # refitted with it held, and their intervals are those of that model (with the
        # delay left free on its bound at 0, they would be too wide for ωn and too narrow
        # elsewhere). The delay's own interval stays the free fit's.
        delay_sigma = sigma[6]

        def held(q):
            return _residual(np.append(q, float(whole)), u_v, yn, ts)

        result = least_squares(held, np.clip(nonlinear[:4], np.array(lower[:4]) + 1e-9,
                                             np.array(upper[:4]) - 1e-9),
                               bounds=(lower[:4], upper[:4]), x_scale='jac', xtol=1e-12,
                               ftol=1e-12, gtol=1e-12, max_nfev=100)
        nonlinear = np.append(result.x, float(whole))
        gains = _linear_gains(_columns(nonlinear, u_v, ts), yn)
        r = _residual(nonlinear, u_v, yn, ts)
        free = [0, 1, 2, 3, 4, 5, 7]                # all but the delay
        jacobian = _full_jacobian(nonlinear, gains, u_v, ts)[:, free]
        sigma = np.zeros(8)
        sigma[free] = _standard_errors(jacobian, r)
        sigma[6] = delay_sigma
    p = [gains[0], *nonlinear[:2], gains[1], *nonlinear[2:], gains[2]]
    fit = 100 * (1 - np.linalg.norm(r) / np.linalg.norm(yn - yn.mean()))
    rms_urad = float(np.sqrt(np.mean(r**2)) * scale / URAD)
    estimates = {}
    for index, name in enumerate(names):
        k, f, z = p[3 * index:3 * index + 3]
        sk, sf, sz = sigma[3 * index:3 * index + 3]
        values = (k * scale / URAD, f, z, p[6] * ts)
        errors = (sk * scale / URAD, sf, sz, sigma[6] * ts)
        interval = {key: (value - _Z95 * error, value + _Z95 * error)
                    for key, value, error in zip(PATH_FIELDS, values, errors, strict=True)}
        low, high = interval['delay_s']
        interval['delay_s'] = (max(low, 0.0), high)       # a delay is not negative
        estimates[name] = ModelPath(*(float(v) for v in values), fit={
            'fit_percent': float(fit), 'residual_rms_urad': rms_urad, 'samples': len(y)},
            interval=interval)
    return estimates


def _standard_errors(jacobian: np.ndarray, residual: np.ndarray) -> np.ndarray:
    """Each parameter's standard error: the larger of σ²(JᵀJ)⁻¹'s and the sandwich
    (JᵀJ)⁻¹ S (JᵀJ)⁻¹'s, S the Newey-West estimate of the scores' long-run covariance
    (g_t = J_t r_t, Bartlett weights over COVARIANCE_LAGS lags). The first is right for white
    residuals; the second widens when a model error correlates them, but falls short by up
    to a tenth when the information sits in a few hundred samples (the residuals there are
    correlated by the fit itself), so neither alone. (A sum over blocks of the record would
    not do at all: it underestimated the spread about twofold.)"""
    bread = np.linalg.pinv(jacobian.T @ jacobian)
    scores = jacobian * residual[:, None]
    meat = scores.T @ scores
    for lag in range(1, COVARIANCE_LAGS + 1):
        weight = 1.0 - lag / (COVARIANCE_LAGS + 1)
        cross = scores[lag:].T @ scores[:-lag]
        meat += weight * (cross + cross.T)
    dof = len(residual) - jacobian.shape[1]
    classic = np.diag(bread) * (residual @ residual) / dof
    sandwich = np.diag(bread @ meat @ bread) * len(residual) / dof
    return np.sqrt(np.maximum(np.maximum(classic, sandwich), 0.0))


def identify_paths(u_v: np.ndarray, measured_rad: np.ndarray, sample_period_s: float,
                   band_hz: Optional[Tuple[float, float]] = None) -> Dict[str, ModelPath]:
    """The four paths of the stage from an open-loop record: ``u_v`` (N, 2) [V] applied over
    each step, ``measured_rad`` (N, 2) the sensors' tilt at each step [rad].

    ``band_hz`` limits where the starting guess looks for each resonance (default: where
    each input is excited).

    Raises
    ------
    IdentificationError
        An input without drive, inputs excited together, a resonance outside its input's
        band, a record too short for the mode's decay.
    """
    u_v = np.asarray(u_v, dtype=float)
    y = np.asarray(measured_rad, dtype=float)
    ts = float(sample_period_s)
    for axis in range(2):
        if not np.any(u_v[:, axis] != 0):
            raise IdentificationError(
                f"paths x{'xy'[axis]} and y{'xy'[axis]}: no drive on u_{'xy'[axis]} (it is 0 "
                'over the whole record): nothing excites them')
    try:
        segments = excited_segments(u_v)
        responses = frequency_responses(u_v, y, ts, (0.0, 0.5 / ts))
    except ValueError as error:
        raise IdentificationError(f'{error} (sweep one input at a time, as '
                                  "config/trajectory_chirp.yaml's axis 'xy' does)") from None
    starts = {}
    for axis, rows in segments:
        name = 'xy'[axis] * 2
        band = _drive_band(u_v[rows, axis], ts)
        if band_hz is not None:
            band = (max(band[0], band_hz[0]), min(band[1], band_hz[1]))
        (gain, fn, damping), passed = _start(responses[name], band)
        starts[name] = (gain, fn, damping)
        low, high = band
        if not passed:
            raise IdentificationError(
                f"path {name}: its response still rises at the top of the band u_{'xy'[axis]} "
                f'excites ([{low:.1f}, {high:.1f}] Hz): the resonance lies above it; sweep past '
                'it')
        if not low <= 0.5 * fn:
            raise IdentificationError(
                f"path {name}: the drive on u_{'xy'[axis]} starts at {low:.1f} Hz; the DC gain "
                f'of its resonance near {fn:.0f} Hz needs it from {0.5 * fn:.0f} Hz or below')
        duration = (rows.stop - rows.start) * ts
        needed = MIN_DECAYS / (damping * 2 * math.pi * fn)
        if duration < needed:
            raise IdentificationError(
                f"path {name}: the record of u_{'xy'[axis]} lasts {duration:.3g} s; its mode "
                f'(fn {fn:.0f} Hz, damping {damping:.3g}) needs at least {needed:.3g} s '
                f'({MIN_DECAYS:g} decay times)')
    # A cross path is weak (about 1 % of the direct ones): its empirical transfer function
    # is mostly noise, so its start is the stage's mode as the direct paths show it.
    mode_hz = 0.5 * (starts['xx'][1] + starts['yy'][1])
    for name in ('xy', 'yx'):
        starts[name] = (0.0, mode_hz, starts[name[1] * 2][2])
    estimates = {}
    for out in range(2):
        estimates.update(_fit_output(out, u_v, y[:, out], ts, starts))
    return {name: estimates[name] for name in PATHS}
