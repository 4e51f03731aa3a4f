"""Reference shapes, as functions of simulated time (SI: rad, s).

- circle, Eq. 38:            θx = R sin(2π f t),  θy = R cos(2π f t)
- inclined ellipse, Eq. 39:  θx = R sin(2π f t),  θy = R cos(2π f t + φ), φ = π/5 in the paper
- hold:                      θx = θx0,  θy = θy0
- step:                      A on the chosen axis (or both) from t0, 0 before
- staircase:                 s · min(⌊t / T_dwell⌋, n): n stairs of s after a first dwell at 0
                             (the paper's resolution test)
- sine:                      A sin(2π f t) on the chosen axis (or both): quasi-static cycles
- chirp:                     A sin(φ(t)), logarithmic sweep f0 → f1 over T_sweep, then 0
                             until the segment ends; axis 'xy' sweeps x in the first segment
                             and y in the second (identification of all four paths)
- csv:                       a file of time_s, theta_x, theta_y (header names the unit, _rad
                             or _urad), linearly interpolated, held beyond its ends

Any shape can start smoothly: ``SmoothStart`` multiplies it by ½(1 − cos(π t / T)) for
t < T, so the circle does not begin with a 600 µrad jump on y. A shape whose peak leaves the
stage's range (±1.21 mrad about x, ±1.19 mrad about y, measured) is refused when it is
built, never clipped.
"""

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Tuple

import numpy as np

from pos_stage_model.units import URAD
from pos_trajectory.errors import TrajectoryConfigError

__all__ = ['Shape', 'Ellipse', 'Hold', 'Step', 'Staircase', 'Sine', 'Chirp', 'CsvTrajectory',
           'SmoothStart', 'STAGE_RANGE_RAD', 'AXES']

STAGE_RANGE_RAD = (1.21e-3, 1.19e-3)
"""Measured tilt range of the stage about x and y [rad]."""

AXES = ('x', 'y', 'both', 'xy')
"""Axis selections: one axis, both at once, or (chirp) x then y."""


def _axis_mask(axis: str, allowed=('x', 'y', 'both')) -> np.ndarray:
    if axis not in allowed:
        raise TrajectoryConfigError(f'axis = {axis!r}: allowed '
                                    + ', '.join(repr(a) for a in allowed))
    return np.array([axis in ('x', 'both'), axis in ('y', 'both')], dtype=float)



COMPILED_FROM_ELEMENTS = 20_000
"""Arrays from this many elements on take the compiled loop (:mod:`pos_trajectory.libm_kernels`,
which imports numba); shorter ones call ``math`` per element, the same glibc functions, so
the values are the same bit for bit either way (test_shapes.py)."""


def _kernels():
    """:mod:`pos_trajectory.libm_kernels`, or None where numba would vectorise with Intel's
    SVML (which rounds otherwise than glibc)."""
    from pos_trajectory import libm_kernels
    return None if libm_kernels.USING_SVML else libm_kernels


def _libm(function, values) -> np.ndarray:
    """``function`` (``math.sin`` or ``math.cos``: glibc's) of each element of ``values``.
    numpy's own vectorised sin, cos and pow pick SIMD code by CPU (AVX-512 or not) and
    differ in the last bit; glibc's are the same on every x86-64 machine, so a reference is
    too. Compiled, they are the same calls (numba lowers ``math.sin`` to glibc's ``sin``;
    test_shapes.py checks the bits), 30 times faster than calling ``math`` per element from
    Python: taken for arrays of :data:`COMPILED_FROM_ELEMENTS` or more."""
    values = np.ascontiguousarray(values, dtype=float)
    kernels = _kernels() if values.size >= COMPILED_FROM_ELEMENTS else None
    if kernels is None:
        return np.asarray(np.frompyfunc(function, 1, 1)(values), dtype=float)
    out = np.empty_like(values)
    {math.sin: kernels.sin_each, math.cos: kernels.cos_each}[function](values.reshape(-1),
                                                                    out.reshape(-1))
    return out


def _libm_pow(base: float, values) -> np.ndarray:
    """glibc's ``pow(base, v)`` of each element of ``values`` (see :func:`_libm`)."""
    values = np.ascontiguousarray(values, dtype=float)
    kernels = _kernels() if values.size >= COMPILED_FROM_ELEMENTS else None
    if kernels is None:
        return np.asarray(np.frompyfunc(lambda v: math.pow(base, v), 1, 1)(values),
                          dtype=float)
    out = np.empty_like(values)
    kernels.pow_each(float(base), values.reshape(-1), out.reshape(-1))
    return out


class Shape:
    """A reference trajectory θ(t) = (θx(t), θy(t)) [rad]."""

    def sample(self, time_s: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def peak_rad(self) -> Tuple[float, float]:
        """Largest |θx|, |θy| over all time [rad]."""
        raise NotImplementedError

    def check_range(self, limit_rad: Tuple[float, float] = STAGE_RANGE_RAD) -> 'Shape':
        """Return self, or raise if the peak on an axis exceeds the stage's range."""
        for axis, peak, limit in zip('xy', self.peak_rad(), limit_rad, strict=True):
            if peak > limit * (1 + 1e-12):
                raise TrajectoryConfigError(
                    f'trajectory peak on {axis} = {peak / URAD:.1f} urad: beyond the stage '
                    f'range of +/-{limit / URAD:.0f} urad')
        return self


@dataclass(frozen=True)
class Ellipse(Shape):
    """θx = Ax sin(2π f t), θy = Ay cos(2π f t + φ); the circle of Eq. 38 has φ = 0.

    Attributes
    ----------
    amplitude_x_rad, amplitude_y_rad : float >= 0
    frequency_hz : float > 0
    phase_y_rad : float
    """

    amplitude_x_rad: float
    amplitude_y_rad: float
    frequency_hz: float
    phase_y_rad: float = 0.0

    def __post_init__(self):
        if not self.frequency_hz > 0:
            raise TrajectoryConfigError(
                f'frequency_hz = {self.frequency_hz!r}: must be > 0 Hz')
        if self.amplitude_x_rad < 0 or self.amplitude_y_rad < 0:
            raise TrajectoryConfigError('amplitudes must be >= 0')

    def sample(self, time_s):
        phase = 2 * math.pi * self.frequency_hz * np.asarray(time_s, dtype=float)
        return (self.amplitude_x_rad * _libm(math.sin, phase),
                self.amplitude_y_rad * _libm(math.cos, phase + self.phase_y_rad))

    def peak_rad(self):
        return self.amplitude_x_rad, self.amplitude_y_rad


@dataclass(frozen=True)
class Hold(Shape):
    """A constant tilt (θx0, θy0) [rad]."""

    x_rad: float
    y_rad: float

    def sample(self, time_s):
        time_s = np.asarray(time_s, dtype=float)
        return np.full(time_s.shape, self.x_rad), np.full(time_s.shape, self.y_rad)

    def peak_rad(self):
        return abs(self.x_rad), abs(self.y_rad)


@dataclass(frozen=True)
class Step(Shape):
    """0 before ``time_s``, ``amplitude_rad`` from then on, on ``axis`` ('x', 'y', 'both').

    With ``rise_s`` > 0 the step is shaped: it rises as ½(1 − cos(π (t − t0) / rise)) over
    ``rise_s``, which keeps its spectrum away from the stage's resonance.
    """

    axis: str
    amplitude_rad: float
    time_s: float
    rise_s: float = 0.0

    def __post_init__(self):
        _axis_mask(self.axis)
        if not self.time_s >= 0:
            raise TrajectoryConfigError(f'step_time_s = {self.time_s!r}: must be >= 0 s')
        if not self.rise_s >= 0:
            raise TrajectoryConfigError(f'step_rise_s = {self.rise_s!r}: must be >= 0 s')

    def sample(self, time_s):
        time_s = np.asarray(time_s, dtype=float)
        if self.rise_s > 0:
            progress = np.clip((time_s - self.time_s) / self.rise_s, 0.0, 1.0)
            level = self.amplitude_rad * 0.5 * (1 - _libm(math.cos, math.pi * progress))
        else:
            level = np.where(time_s >= self.time_s - 1e-12, self.amplitude_rad, 0.0)
        mask = _axis_mask(self.axis)
        return mask[0] * level, mask[1] * level

    def peak_rad(self):
        return tuple(float(m) * abs(self.amplitude_rad) for m in _axis_mask(self.axis))


@dataclass(frozen=True)
class Staircase(Shape):
    """``count`` stairs of ``step_rad``, each held ``dwell_s``, after a first dwell at 0."""

    axis: str
    step_rad: float
    dwell_s: float
    count: int

    def __post_init__(self):
        _axis_mask(self.axis)
        if not self.dwell_s > 0:
            raise TrajectoryConfigError(f'stair_dwell_s = {self.dwell_s!r}: must be > 0 s')
        if not self.count >= 1:
            raise TrajectoryConfigError(f'stair_count = {self.count!r}: must be >= 1')

    def sample(self, time_s):
        time_s = np.asarray(time_s, dtype=float)
        # The small offset keeps t = k·dwell on the new stair despite rounding of k·Ts.
        stair = np.minimum(np.floor(time_s / self.dwell_s + 1e-9), self.count)
        level = self.step_rad * stair
        mask = _axis_mask(self.axis)
        return mask[0] * level, mask[1] * level

    def peak_rad(self):
        return tuple(float(m) * abs(self.step_rad) * self.count for m in _axis_mask(self.axis))


@dataclass(frozen=True)
class Sine(Shape):
    """A sin(2π f t) on ``axis`` ('x', 'y', 'both')."""

    axis: str
    amplitude_rad: float
    frequency_hz: float

    def __post_init__(self):
        _axis_mask(self.axis)
        if not self.frequency_hz > 0:
            raise TrajectoryConfigError(f'frequency_hz = {self.frequency_hz!r}: must be > 0 Hz')

    def sample(self, time_s):
        wave = self.amplitude_rad * _libm(math.sin, 2 * math.pi * self.frequency_hz
                                          * np.asarray(time_s, dtype=float))
        mask = _axis_mask(self.axis)
        return mask[0] * wave, mask[1] * wave

    def peak_rad(self):
        return tuple(float(m) * abs(self.amplitude_rad) for m in _axis_mask(self.axis))


@dataclass(frozen=True)
class Chirp(Shape):
    """Logarithmic sweep A sin(φ(t)), f(t) = f0 (f1/f0)^(t/T), over ``sweep_s``, then 0.

    φ(t) = 2π f0 T / ln(f1/f0) · ((f1/f0)^(t/T) − 1). Axis 'xy': x sweeps over
    [0, sweep_s], y over [segment_s, segment_s + sweep_s]; the rest of each segment is 0 so
    the response decays before the other axis starts.
    """

    axis: str
    amplitude_rad: float
    start_hz: float
    end_hz: float
    sweep_s: float
    segment_s: float

    def __post_init__(self):
        _axis_mask('both' if self.axis == 'xy' else self.axis, AXES)
        if not 0 < self.start_hz < self.end_hz:
            raise TrajectoryConfigError(
                f'chirp_start_hz = {self.start_hz!r}, chirp_end_hz = {self.end_hz!r}: '
                'need 0 < start < end')
        if not 0 < self.sweep_s <= self.segment_s:
            raise TrajectoryConfigError(
                f'chirp_sweep_s = {self.sweep_s!r}, chirp_segment_s = {self.segment_s!r}: '
                'need 0 < sweep <= segment')

    def _sweep(self, time_s):
        ratio = self.end_hz / self.start_hz
        inside = (time_s >= 0) & (time_s < self.sweep_s)
        phase = (2 * math.pi * self.start_hz * self.sweep_s / math.log(ratio)
                 * (_libm_pow(ratio, time_s / self.sweep_s) - 1.0))
        return np.where(inside, self.amplitude_rad * _libm(math.sin, phase), 0.0)

    def sample(self, time_s):
        time_s = np.asarray(time_s, dtype=float)
        if self.axis == 'xy':
            return self._sweep(time_s), self._sweep(time_s - self.segment_s)
        wave = self._sweep(time_s)
        mask = _axis_mask(self.axis)
        return mask[0] * wave, mask[1] * wave

    def peak_rad(self):
        if self.axis == 'xy':
            return abs(self.amplitude_rad), abs(self.amplitude_rad)
        return tuple(float(m) * abs(self.amplitude_rad) for m in _axis_mask(self.axis))


class CsvTrajectory(Shape):
    """A trajectory from a CSV file with header ``time_s,theta_x_<unit>,theta_y_<unit>``.

    ``<unit>`` is ``rad`` or ``urad``. Times must increase strictly; values between rows are
    interpolated linearly and held before the first and after the last row.
    """

    UNITS = {'rad': 1.0, 'urad': URAD}

    def __init__(self, path):
        self.path = Path(path)
        try:
            with self.path.open(newline='', encoding='utf-8') as stream:
                rows = [row for row in csv.reader(stream) if row and not row[0].startswith('#')]
        except OSError as error:
            raise TrajectoryConfigError(f'csv_file = {str(path)!r}: cannot read '
                                        f'({error.strerror})') from None
        if not rows:
            raise TrajectoryConfigError(f'csv_file = {str(path)!r}: empty')
        header = [cell.strip() for cell in rows[0]]
        unit = header[1].rsplit('_', 1)[-1] if len(header) == 3 else ''
        expected = ['time_s', f'theta_x_{unit}', f'theta_y_{unit}']
        if unit not in self.UNITS or header != expected:
            raise TrajectoryConfigError(
                f'csv_file = {str(path)!r}: header {",".join(header)!r}: expected '
                "'time_s,theta_x_rad,theta_y_rad' or 'time_s,theta_x_urad,theta_y_urad'")
        data = []
        for number, row in enumerate(rows[1:], start=2):
            try:
                values = [float(cell) for cell in row]
            except ValueError:
                values = []
            if len(values) != 3 or not all(math.isfinite(v) for v in values):
                raise TrajectoryConfigError(f'csv_file = {str(path)!r}: row {number} '
                                            f'{",".join(row)!r}: expected 3 finite numbers')
            data.append(values)
        if not data:
            raise TrajectoryConfigError(f'csv_file = {str(path)!r}: no data rows')
        table = np.array(data)
        if np.any(np.diff(table[:, 0]) <= 0):
            raise TrajectoryConfigError(f'csv_file = {str(path)!r}: time_s must increase '
                                        'strictly from row to row')
        self.time_s = table[:, 0]
        self.theta_rad = table[:, 1:] * self.UNITS[unit]

    def sample(self, time_s):
        time_s = np.asarray(time_s, dtype=float)
        return (np.interp(time_s, self.time_s, self.theta_rad[:, 0]),
                np.interp(time_s, self.time_s, self.theta_rad[:, 1]))

    def peak_rad(self):
        peak = np.max(np.abs(self.theta_rad), axis=0)
        return float(peak[0]), float(peak[1])


@dataclass(frozen=True)
class SmoothStart(Shape):
    """``shape`` multiplied by ½(1 − cos(π t / T)) for t < T = ``duration_s``."""

    shape: Shape
    duration_s: float

    def sample(self, time_s):
        time_s = np.asarray(time_s, dtype=float)
        ramp = np.where(time_s < self.duration_s,
                        0.5 * (1 - _libm(math.cos, math.pi * np.clip(time_s, 0, None)
                                         / self.duration_s)), 1.0)
        x, y = self.shape.sample(time_s)
        return ramp * x, ramp * y

    def peak_rad(self):
        return self.shape.peak_rad()
