"""The safety step: a tilt envelope, a growing-oscillation detector and the shaped safe ramp.

Written once as numba kernels, called after the law and before the stage by every loop (the
ROS-free loop, the controller node, the real-time loop). Each step
:func:`safety_step` (:func:`safety_advance` on scalars, in the compiled loops) reads the
measurement y(k) (2,) [rad] and the law's drive (2,) [V] and writes the drive the stage
gets: the law's, bit for bit, until a check trips; from then on a ramp from the drive the
stage held at the trip to 0 V.

Checks (``docs/safety.md`` has the figures):

- **Reading**: a non-finite y, or |y| above ``max_reading`` (beyond where the stage can
  be: a sensor fault).
- **Envelope**: the predicted amplitude of the tilt mode per axis,
  A(k) = sqrt(θ² + (θ̇/ωn)²), against ``envelope`` [rad]. A stage ringing at its lightly
  damped mode reaches A even when θ itself is still small, so cutting on A (not on |θ|)
  keeps the free stage inside the envelope. From two samples::

      θ̂      = (y(k) + y(k−1)) / (2 cos(ωn Ts / 2))
      θ̇̂ / ωn = (y(k) − y(k−1)) / (2 sin(ωn Ts / 2))

  the midpoint and the difference quotient, corrected for sampling, so that A is exactly
  the amplitude of any sampled sinusoid at ωn (the invariant
  A² sin²(ωTs) = y(k)² − 2 cos(ωTs) y(k) y(k−1) + y(k−1)²) and, for a still stage,
  |y| / cos(ωn Ts / 2) (2.5 % above |y| at 710 Hz and 10 kHz: conservative). Sensor noise
  is not filtered (a filter would delay the trip): with σ = 0.71 µrad the rate term's noise
  is σ √2 / (2 sin(ωn Ts / 2)) = 2.3 µrad rms, 0.2 % of the default envelope.
- **Growing oscillation** (closed loop only: an open-loop chirp rings the mode on purpose):
  the moving part of y, the rate term |θ̇̂ / ωn| above (a still stage gives 0, the 1 Hz
  circle 0.85 µrad, an oscillation of amplitude a at f about a f / fn). Its peak over each
  window of ``window_steps`` steps; the detector trips when the peak has risen in each of
  the last ``windows`` windows, by at least ``growth`` in all since the rise began, and is at
  least ``floor`` [rad]. A step's or a load change's ringing rises for a window or two and
  decays (the antenna's mount on circle_mvstc_load_switch: at most 5 windows in a row);
  noise (2.3 µrad rms) stays far below the floor; an unstable loop grows window after window
  (the unloaded PID on the loaded stage, its 92 Hz oscillation). It is for slow growth
  below the envelope: a loop that grows within a window is the envelope's.

Safe state: the drive held at the trip, u_trip (the last drive the stage was given, 0 V
before any), goes to 0 V along u(j) = u_trip (1 + cos(π j / N)) / 2, j = 1 … N, N =
``ramp_steps``: a raised-cosine ramp over several periods of the mode. Its fastest change is
π |u_trip| / (2 N Ts) [V/s]; its spectrum falls as 1/ω³, so the residual ringing of the mode
is a small fraction of the static change (a step rings it to nearly twice the change at
ζ ≈ 0.008). The cause, the step and the axis and value that tripped are kept in ``status``.

A trip from outside (:func:`trip`: reference watchdog, missed deadlines, link loss) takes
the same ramp. ``enabled`` switches off the checks on the readings only: a trip from
outside always ends in the safe state.

State: a :class:`SafetyState` of structured arrays read by name, like the laws'.
"""

import math
from dataclasses import dataclass
from typing import Any, Mapping, NamedTuple, Optional

import numpy as np
from numba import njit

from pos_controller.errors import ControllerConfigError
from pos_controller.open_loop import OpenLoop
from pos_controller.parameters import PARAMETERS
from pos_stage_model.units import URAD

__all__ = ['default_safety', 'SafetyState', 'SafetyTrip', 'SAFETY_CAUSES', 'CAUSE_NONE',
           'CAUSE_ENVELOPE',
           'CAUSE_OSCILLATION', 'CAUSE_NON_FINITE', 'CAUSE_OUT_OF_RANGE',
           'CAUSE_REFERENCE_WATCHDOG', 'CAUSE_MISSED_DEADLINES', 'CAUSE_LINK_LOSS',
           'CAUSE_EXTERNAL', 'safety_step', 'safety_advance', 'law_and_safety', 'trip',
           'safety_state', 'safety_state_from_values',
           'safety_trip', 'ramp_profile', 'zvd_shaper', 'amplitude_scales']

SAFETY_CAUSES = ('none', 'tilt_envelope', 'growing_oscillation', 'non_finite_reading',
                 'reading_out_of_range', 'reference_watchdog', 'missed_deadlines',
                 'link_loss', 'external')
"""The names of the causes, indexed by ``status['cause']``."""
(CAUSE_NONE, CAUSE_ENVELOPE, CAUSE_OSCILLATION, CAUSE_NON_FINITE, CAUSE_OUT_OF_RANGE,
 CAUSE_REFERENCE_WATCHDOG, CAUSE_MISSED_DEADLINES, CAUSE_LINK_LOSS,
 CAUSE_EXTERNAL) = range(len(SAFETY_CAUSES))

SAFETY_SETTINGS = np.dtype([
    ('enabled', np.bool_), ('detector', np.bool_), ('envelope', np.float64),
    ('max_reading', np.float64), ('position_scale', np.float64), ('rate_scale', np.float64),
    ('window_steps', np.int64), ('windows', np.int64),
    ('growth', np.float64), ('floor', np.float64), ('ramp_steps', np.int64)], align=True)
"""The settings: checks on, detector on (closed loop), envelope [rad], max_reading [rad],
the scales of θ̂ and θ̇̂/ωn (module docstring), the detector's window [steps], windows,
growth [-] and floor [rad], and the ramp's N [steps]."""

SAFETY_STATUS = np.dtype([
    ('step', np.int64), ('tripped', np.bool_), ('done', np.bool_), ('cause', np.int64),
    ('trip_step', np.int64), ('trip_axis', np.int64), ('trip_value', np.float64),
    ('ramp_index', np.int64), ('u_last', np.float64, (2,)), ('u_trip', np.float64, (2,)),
    ('samples', np.int64), ('previous', np.float64, (2,)), ('rate', np.float64, (2,)),
    ('amplitude', np.float64, (2,)), ('peak_amplitude', np.float64, (2,))], align=True)
"""The status: steps begun, tripped, ramp done (drive at 0 V), the cause (index of
:data:`SAFETY_CAUSES`), the step it tripped at, the axis (-1: none) and value [rad] that
tripped it, the ramp's index j, the last drive given and the drive at the trip [V], readings
seen, y(k−1) [rad], the rate term θ̇̂/ωn and the predicted amplitude of this step and its
largest so far [rad]."""

DETECTOR_AXIS = np.dtype([
    ('window_peak', np.float64), ('in_window', np.int64), ('last_peak', np.float64),
    ('rising', np.int64), ('rise_base', np.float64), ('largest', np.float64),
    ('most_rises', np.int64)], align=True)
"""One axis of the oscillation detector: the current window's peak and its steps so far,
the last complete window's peak [rad], windows risen in a row, the peak the rise began
from [rad], the largest detector value so far [rad] and the most windows risen in a row to
a peak at or above the floor (the margin to ``windows``)."""


class SafetyState(NamedTuple):
    """``settings`` (1,) SAFETY_SETTINGS, ``status`` (1,) SAFETY_STATUS, ``detector`` (2,)
    DETECTOR_AXIS, ``ramp`` (N + 1,) the ramp's factors (1 … 0)."""

    settings: np.ndarray
    status: np.ndarray
    detector: np.ndarray
    ramp: np.ndarray


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _trip(status, cause, step, axis, value):
    if status.tripped:
        return False
    status.tripped = True
    status.cause = cause
    status.trip_step = step
    status.trip_axis = axis
    status.trip_value = value
    status.ramp_index = 0
    status.u_trip[0] = status.u_last[0]
    status.u_trip[1] = status.u_last[1]
    return True


@njit(cache=True, nogil=True, error_model='numpy')
def trip(state, cause, step):
    """Trip from outside (``cause`` an index of :data:`SAFETY_CAUSES`, at ``step``): the
    next :func:`safety_step` begins the ramp. Returns True unless already tripped (the
    first cause is kept)."""
    return _trip(state.status[0], cause, step, -1, math.nan)


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _detect(axis_state, value, settings):
    """One step of an axis's detector with value ≥ 0 [rad]; True when it trips."""
    if value > axis_state.largest:
        axis_state.largest = value
    if value > axis_state.window_peak:
        axis_state.window_peak = value
    axis_state.in_window += 1
    if axis_state.in_window < settings.window_steps:
        return False
    peak = axis_state.window_peak
    if peak > axis_state.last_peak:
        if axis_state.rising == 0:
            axis_state.rise_base = axis_state.last_peak
        axis_state.rising += 1
    else:
        axis_state.rising = 0
    axis_state.last_peak = peak
    if peak >= settings.floor and axis_state.rising > axis_state.most_rises:
        axis_state.most_rises = axis_state.rising
    axis_state.window_peak = 0.0
    axis_state.in_window = 0
    return (axis_state.rising >= settings.windows and peak >= settings.floor
            and peak >= settings.growth * axis_state.rise_base)


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _check(y0, y1, settings, status, detector_x, detector_y, step):
    """The checks on y(k) = (y0, y1) [rad] of a step not yet tripped; True when one trips."""
    tripped_now = False
    for axis in range(2):
        y = y0 if axis == 0 else y1
        if not math.isfinite(y):
            tripped_now = _trip(status, CAUSE_NON_FINITE, step, axis, y) or tripped_now
        elif abs(y) > settings.max_reading:
            tripped_now = _trip(status, CAUSE_OUT_OF_RANGE, step, axis, y) or tripped_now
    if status.tripped:
        return tripped_now
    for axis in range(2):
        y = y0 if axis == 0 else y1
        previous = status.previous[axis] if status.samples > 0 else y
        position = settings.position_scale * (y + previous)
        rate = settings.rate_scale * (y - previous)
        amplitude = math.sqrt(position * position + rate * rate)
        status.rate[axis] = rate
        status.amplitude[axis] = amplitude
        if amplitude > status.peak_amplitude[axis]:
            status.peak_amplitude[axis] = amplitude
        if amplitude > settings.envelope:
            tripped_now = _trip(status, CAUSE_ENVELOPE, step, axis, amplitude) or tripped_now
    if settings.detector and status.samples > 0:
        for axis in range(2):
            detector = detector_x if axis == 0 else detector_y
            if _detect(detector, abs(status.rate[axis]), settings):
                tripped_now = _trip(status, CAUSE_OSCILLATION, step, axis,
                                    detector.last_peak) or tripped_now
    status.previous[0] = y0
    status.previous[1] = y1
    status.samples += 1
    return tripped_now


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def _advance(y0, y1, u0, u1, settings, status, detector_x, detector_y, index, last, factor):
    """:func:`safety_advance` on the records and the ramp's next factor (``index`` of
    ``last``), which it reads before any branch."""
    step = status.step
    status.step = step + 1
    tripped_now = False
    if not status.tripped and settings.enabled:
        tripped_now = _check(y0, y1, settings, status, detector_x, detector_y, step)
    if status.tripped:
        status.ramp_index = index
        u0 = status.u_trip[0] * factor
        u1 = status.u_trip[1] * factor
        if index == last:
            status.done = True
    # The stage keeps its last finite drive (the plant rejects a non-finite one): so do we.
    if math.isfinite(u0):
        status.u_last[0] = u0
    if math.isfinite(u1):
        status.u_last[1] = u1
    return tripped_now, status.done, u0, u1


@njit(cache=True, nogil=True, error_model='numpy', inline='always')
def safety_advance(y0, y1, u0, u1, state):
    """One step on scalars, for the compiled loops: y(k) [rad] and the law's drive u0, u1
    [V] → (tripped at this step, the ramp done, the drive the stage gets x, y [V]).

    Every array of ``state`` is read here, before any branch; below, only its records and
    scalars. A view of an array kept past a branch costs numba two reference-count calls
    per step that LLVM cannot remove (and that keep it from holding the loop's values in
    registers): 5-10 % of the PID loop with the checks off. The ramp's next factor is
    read every step for that reason (its index is 1 until a trip: ``ramp_index`` is 0)."""
    last = len(state.ramp) - 1
    index = min(state.status[0].ramp_index + 1, last)
    return _advance(y0, y1, u0, u1, state.settings[0], state.status[0], state.detector[0],
                    state.detector[1], index, last, state.ramp[index])


@njit(cache=True, nogil=True, error_model='numpy', inline='always', _nrt=False)
def safety_step(measured_rad, u_law, state, u_out):
    """One step: y(k) (2,) [rad] and the law's drive u_law (2,) [V] → u_out (2,) [V], the
    law's until tripped, then the ramp. Returns True at the step it trips."""
    tripped_now, _, u_x, u_y = safety_advance(measured_rad[0], measured_rad[1], u_law[0],
                                              u_law[1], state)
    u_out[0] = u_x
    u_out[1] = u_y
    return tripped_now


def law_and_safety(law, reference_rad, measured_rad, state: SafetyState,
                   applied: np.ndarray):
    """A law's step and the safety step, as a node steps them: (the law's
    :class:`~pos_controller.law.LawOutput`, whether the safety step tripped at this step);
    the drive the stage gets into ``applied`` (2,) [V]. One compiled call for a law whose
    class has a ``safe_update`` (the PID, the supervised controller), else ``update`` and
    :func:`safety_step` (so a wrapper that overrides ``update`` is stepped through it)."""
    safe_update = getattr(type(law), 'safe_update', None)
    if safe_update is not None:
        return safe_update(law, reference_rad, measured_rad, state, applied)
    output = law.update(reference_rad, measured_rad)
    return output, safety_step(np.asarray(measured_rad, dtype=float),
                               np.asarray(output[0], dtype=float), state, applied)


def zvd_shaper(mode_frequency_hz: float, damping_ratio: float, sample_period_s: float):
    """The ZVD shaper of the mode in whole samples: (amplitudes (3,), delays (3,) [steps]).

    Impulses 1, 2K, K² over (1 + K)², K = exp(−ζπ / √(1 − ζ²)), half a damped period
    apart (rounded to a sample: 7 at 710 Hz and 10 kHz, the shaper's 714 Hz)."""
    root = math.sqrt(1.0 - damping_ratio ** 2)
    k = math.exp(-damping_ratio * math.pi / root)
    half_period = max(1, int(round(0.5 / (mode_frequency_hz * root * sample_period_s))))
    amplitudes = np.array([1.0, 2.0 * k, k * k]) / (1.0 + k) ** 2
    return amplitudes, np.array([0, half_period, 2 * half_period])


def ramp_profile(ramp_steps: int, amplitudes=(1.0,), delays=(0,)) -> np.ndarray:
    """The safe ramp's factors on the drive at the trip, 1 … 0 (index j = steps after
    the trip): a raised-cosine step down (1 + cos(π j / N)) / 2 over N = ``ramp_steps``
    (≥ 1) steps, convolved with a shaper's impulses (``amplitudes`` summing to 1, at
    ``delays`` [steps]); N + the last delay + 1 values, the last exactly 0."""
    length = ramp_steps + int(max(delays)) + 1
    j = np.arange(length, dtype=float)
    fall = 0.5 * (1.0 - np.cos(np.pi * np.minimum(j, ramp_steps) / ramp_steps))
    removed = np.zeros(length)
    for amplitude, delay in zip(amplitudes, delays, strict=True):
        removed[delay:] += amplitude * fall[:length - delay]
    profile = 1.0 - removed
    profile[-1] = 0.0
    return profile


def amplitude_scales(mode_frequency_hz: float, sample_period_s: float):
    """(position, rate) scales of the module docstring for ωn Ts."""
    half = math.pi * mode_frequency_hz * sample_period_s
    return 0.5 / math.cos(half), 0.5 / math.sin(half)


_DEFAULT = PARAMETERS.default


def safety_state(sample_period_s: float, closed_loop: bool, *,
                 enabled: bool = _DEFAULT('safety.enabled'),
                 envelope_rad: float = _DEFAULT('safety.envelope_urad') * URAD,
                 mode_frequency_hz: float = _DEFAULT('safety.mode_frequency_hz'),
                 mode_damping: float = _DEFAULT('safety.mode_damping'),
                 max_reading_rad: float = _DEFAULT('safety.max_reading_urad') * URAD,
                 ramp_s: float = _DEFAULT('safety.ramp_s'),
                 shaped: bool = _DEFAULT('safety.shaped'),
                 detector: bool = _DEFAULT('safety.oscillation.enabled'),
                 window_steps: int = _DEFAULT('safety.oscillation.window_steps'),
                 windows: int = _DEFAULT('safety.oscillation.windows'),
                 growth: float = _DEFAULT('safety.oscillation.growth'),
                 floor_rad: float = _DEFAULT('safety.oscillation.floor_urad') * URAD
                 ) -> SafetyState:
    """A safety state before its first step (units in the names; module docstring; the
    defaults are the controller parameters' ``safety.*``).

    Raises
    ------
    ControllerConfigError
        ωn Ts not below π (the mode above the Nyquist frequency) or the ramp shorter than
        one sample.
    """
    if not 0 < mode_frequency_hz * sample_period_s < 0.5:
        raise ControllerConfigError(
            f"parameter 'safety.mode_frequency_hz' = {mode_frequency_hz!r}: must be below "
            f'the Nyquist frequency {0.5 / sample_period_s:g} Hz')
    ramp_steps = int(round(ramp_s / sample_period_s))
    if ramp_steps < 1:
        raise ControllerConfigError(f"parameter 'safety.ramp_s' = {ramp_s!r}: must be at "
                                    f'least one sample period ({sample_period_s:g} s)')
    settings = np.zeros(1, SAFETY_SETTINGS)
    record = settings[0]
    record['enabled'] = enabled
    record['detector'] = detector and closed_loop
    record['envelope'] = envelope_rad
    record['max_reading'] = max_reading_rad
    record['position_scale'], record['rate_scale'] = amplitude_scales(mode_frequency_hz,
                                                                      sample_period_s)
    record['window_steps'] = window_steps
    record['windows'] = windows
    record['growth'] = growth
    record['floor'] = floor_rad
    record['ramp_steps'] = ramp_steps
    status = np.zeros(1, SAFETY_STATUS)
    status[0]['trip_step'] = -1
    status[0]['trip_axis'] = -1
    if not 0 <= mode_damping < 1:
        raise ControllerConfigError(f"parameter 'safety.mode_damping' = {mode_damping!r}: "
                                    'must be in [0, 1)')
    shaper = (zvd_shaper(mode_frequency_hz, mode_damping, sample_period_s) if shaped
              else ((1.0,), (0,)))
    detector = np.zeros(2, DETECTOR_AXIS)
    detector['last_peak'] = math.inf        # the first window is the base, not a rise
    return SafetyState(settings, status, detector, ramp_profile(ramp_steps, *shaper))


def safety_state_from_values(values: Mapping[str, Any], sample_period_s: float,
                             closed_loop: bool) -> SafetyState:
    """The safety state of the controller's parameter values (``safety.*``)."""
    return safety_state(
        sample_period_s, closed_loop, enabled=values['safety.enabled'],
        envelope_rad=values['safety.envelope_urad'] * URAD,
        mode_frequency_hz=values['safety.mode_frequency_hz'],
        mode_damping=values['safety.mode_damping'], shaped=values['safety.shaped'],
        max_reading_rad=values['safety.max_reading_urad'] * URAD,
        ramp_s=values['safety.ramp_s'], detector=values['safety.oscillation.enabled'],
        window_steps=values['safety.oscillation.window_steps'],
        windows=values['safety.oscillation.windows'],
        growth=values['safety.oscillation.growth'],
        floor_rad=values['safety.oscillation.floor_urad'] * URAD)


def default_safety(law, sample_period_s: float, enabled: bool = True) -> SafetyState:
    """The safety step with the controller's default parameters (the detector on unless
    ``law`` is the open loop), its checks on or off."""
    values = dict(PARAMETERS.defaults(), **{'safety.enabled': enabled})
    return safety_state_from_values(values, sample_period_s,
                                    closed_loop=not isinstance(law, OpenLoop))


@dataclass(frozen=True)
class SafetyTrip:
    """What tripped: the cause's name, the step and time [s] of the trip, the axis (-1
    from outside) and value [rad] that tripped it, and whether the ramp reached 0 V."""

    cause: str
    step: int
    time_s: float
    axis: int
    value_rad: float
    done: bool

    def line(self) -> str:
        """One line for a person."""
        where = '' if self.axis < 0 else (f" (axis {'xy'[self.axis]}, "
                                          f'{self.value_rad / URAD:.0f} urad)')
        return f'{self.cause}{where} at t = {self.time_s:.4f} s (step {self.step})'


def safety_trip(state: SafetyState, sample_period_s: float) -> Optional[SafetyTrip]:
    """The trip recorded in ``state``, or None."""
    status = state.status[0]
    if not status['tripped']:
        return None
    step = int(status['trip_step'])
    return SafetyTrip(SAFETY_CAUSES[int(status['cause'])], step, step * sample_period_s,
                      int(status['trip_axis']), float(status['trip_value']),
                      bool(status['done']))
