"""Pointing metrics computed from recorded signals (ROS-free; SI in, µrad out where named).

Conventions (docs/architecture.md): reported tracking error = true tilt − reference at the same
step; a staircase step is resolved when each stair's mean (second half of the stair) differs
from the previous stair's by the step size ± 30 % and the stair's standard deviation is
under half the step; the hysteresis ratio is the largest gap between the ascending and
descending branches of a quasi-static cycle over the output's peak-to-peak
(:func:`pos_stage_model.hysteresis_ratio.loop_ratio`, the one definition the plant is
calibrated with).
"""

from dataclasses import dataclass, field
from fractions import Fraction
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from pos_stage_model.hysteresis_ratio import loop_ratio
from pos_stage_model.response import eq27_discrete_response
from pos_stage_model.units import URAD

__all__ = ['AxisErrorStats', 'ExactSum', 'TrackingAccumulator', 'tracking_error_stats',
           'align_by_step', 'StepMetrics',
           'step_responses', 'on_target_time', 'Stair', 'StaircaseMetrics', 'staircase',
           'LoopMetrics', 'hysteresis_loops', 'FrequencyResponse', 'frequency_responses',
           'compare_with_eq27', 'last_cycle', 'excited_segments']


@dataclass(frozen=True)
class AxisErrorStats:
    """Error statistics of one axis over a window [µrad]."""

    max_abs_urad: float
    rms_urad: float
    samples: int


def align_by_step(steps_a: np.ndarray, steps_b: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Indices (ia, ib) with steps_a[ia] == steps_b[ib], in step order."""
    _, ia, ib = np.intersect1d(steps_a, steps_b, assume_unique=True, return_indices=True)
    return ia, ib


class ExactSum:
    """The sum of float64 values added block by block, held exactly (as integers per binary
    exponent) and rounded once, correctly, when read: so the result does not depend on how
    the values were cut into blocks, nor on the order of the additions.

    (numpy's ``np.sum`` of one array sums pairwise: its relative error for non-negative
    values is at most about (16 + 3 + log2(n / 128)) · 2⁻⁵³, 3.9e-15 for n = 6·10⁶; an exact
    sum differs from it by no more than that.)
    """

    _CHUNK = 1 << 20          # values per bincount: every partial sum below 2^53 (exact)

    def __init__(self):
        self._parts: Dict[int, int] = {}     # exponent e -> integer I: the sum holds I·2^e
        self._special = 0.0                  # the sum of the non-finite values (inf, NaN)

    def add(self, values) -> None:
        """Add every value of ``values`` (any shape, float64)."""
        values = np.asarray(values, dtype=np.float64).ravel()
        finite = np.isfinite(values)
        if not finite.all():
            self._special += float(np.sum(values[~finite]))
            values = values[finite]
        values = values[values != 0]
        for start in range(0, len(values), self._CHUNK):
            mantissa, exponent = np.frexp(values[start:start + self._CHUNK])
            integer = np.ldexp(mantissa, 53).astype(np.int64)   # value = integer·2^(e−53)
            high, low = integer >> 26, integer & ((1 << 26) - 1)
            exponents, which = np.unique(exponent, return_inverse=True)
            highs = np.bincount(which, weights=high.astype(np.float64))
            lows = np.bincount(which, weights=low.astype(np.float64))
            for e, h, lo in zip(exponents.tolist(), highs.tolist(), lows.tolist(),
                                strict=True):
                self._parts[e - 53] = self._parts.get(e - 53, 0) + (int(h) << 26) + int(lo)

    def value(self) -> float:
        """The sum, correctly rounded to float64."""
        if self._special != 0 or self._special != self._special:
            return self._special
        if not self._parts:
            return 0.0
        low = min(self._parts)
        total = sum(integer << (e - low) for e, integer in self._parts.items())
        return float(Fraction(total) * Fraction(2) ** low)


class TrackingAccumulator:
    """Max |e| and RMS e per axis of e = truth − reference over an inclusive window,
    computed block by block (memory independent of the record's length).

    Parameters
    ----------
    sample_period_s : float
        Ts [s]; sample k is at t = k Ts.
    window_s : (start, end)
        Inclusive window in simulated time [s].

    The max is exact; the mean square is an :class:`ExactSum` divided by the count, so it
    is the same however the record is cut (it may differ from numpy's pairwise ``np.mean``
    of the whole array in the last bits: see :class:`ExactSum`).
    """

    def __init__(self, sample_period_s: float, window_s: Tuple[float, float]):
        self.sample_period_s = sample_period_s
        self.window_s = (float(window_s[0]), float(window_s[1]))
        self._max = [None, None]
        self._squares = [ExactSum(), ExactSum()]
        self._samples = 0

    def add(self, steps: np.ndarray, truth_rad: np.ndarray, reference_rad: np.ndarray
            ) -> None:
        """Samples at ``steps`` (n,) int: true tilt and reference (n, 2) [rad]."""
        time_s = np.asarray(steps) * self.sample_period_s
        inside = ((time_s >= self.window_s[0] - 1e-12)
                  & (time_s <= self.window_s[1] + 1e-12))
        error = (np.asarray(truth_rad) - np.asarray(reference_rad))[inside]
        if not len(error):
            return
        self._samples += len(error)
        for index in range(2):
            e = error[:, index]
            peak = np.max(np.abs(e))
            self._max[index] = peak if self._max[index] is None else np.maximum(
                self._max[index], peak)                       # NaN, if any, stays
            self._squares[index].add(e**2)

    def result(self) -> Dict[str, AxisErrorStats]:
        """The statistics of the samples added [µrad] (NaN and 0 samples for none)."""
        result = {}
        for index, axis in enumerate('xy'):
            if not self._samples:
                result[axis] = AxisErrorStats(float('nan'), float('nan'), 0)
                continue
            mean_square = self._squares[index].value() / self._samples
            result[axis] = AxisErrorStats(float(self._max[index] / URAD),
                                          float(np.sqrt(mean_square) / URAD),
                                          int(self._samples))
        return result


def tracking_error_stats(steps: np.ndarray, truth_rad: np.ndarray, reference_rad: np.ndarray,
                         sample_period_s: float, window_s: Tuple[float, float]
                         ) -> Dict[str, AxisErrorStats]:
    """Max |e| and RMS e per axis of e = truth − reference over ``window_s``
    (:class:`TrackingAccumulator` over one block).

    Parameters
    ----------
    steps : (N,) int
        Step index of each sample.
    truth_rad, reference_rad : (N, 2) float
        True tilt and reference at those steps [rad].
    sample_period_s : float
        Ts [s]; sample k is at t = k Ts.
    window_s : (start, end)
        Inclusive window in simulated time [s].
    """
    accumulator = TrackingAccumulator(sample_period_s, window_s)
    accumulator.add(steps, truth_rad, reference_rad)
    return accumulator.result()


def _reference_changes(reference: np.ndarray, min_step_rad: float) -> np.ndarray:
    """Indices k where |r(k) − r(k−1)| > min_step_rad."""
    return np.flatnonzero(np.abs(np.diff(reference)) > min_step_rad) + 1


# -- steps ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class StepMetrics:
    """One reference step on one axis.

    Attributes
    ----------
    axis : str
    time_s : float
        When the reference stepped [s].
    amplitude_urad : float
        Size of the step [µrad]; 0 for a transition back to its start level (a pulse),
        whose relative metrics (settling, overshoot) are then NaN: see :attr:`back_to_start`.
    settling_time_s : float
        From the step until |e| stays within ``tolerance`` × |step| (3 %) [s]; NaN if never,
        or if the step has no size.
    overshoot_percent : float
        Largest excursion beyond the new level, as a percentage of the step (≥ 0); NaN if
        the step has no size.
    cross_axis_peak_urad : float
        Largest |error| of the other axis while this step settles (until the next step) [µrad].
    on_target_time_s : float
        From the step until |e| has stayed within the on-target tolerance for the dwell
        time (the moment a piezo controller raises its on-target flag) [s]; NaN if never.
    """

    axis: str
    time_s: float
    amplitude_urad: float
    settling_time_s: float
    overshoot_percent: float
    cross_axis_peak_urad: float
    on_target_time_s: float

    @property
    def back_to_start(self) -> bool:
        """A transition back to its start level: no size, no relative metrics."""
        return self.amplitude_urad == 0


def on_target_time(error_rad: np.ndarray, sample_period_s: float, tolerance_rad: float,
                   dwell_s: float) -> float:
    """Time from the first sample until |e| has been ≤ tolerance for ``dwell_s`` [s].

    The flag rises at the end of the first run of in-tolerance samples that spans the dwell
    (``round(dwell / Ts)`` samples); NaN if it never does.
    """
    needed = max(1, int(round(dwell_s / sample_period_s)))
    inside = np.abs(error_rad) <= tolerance_rad
    run = 0
    for index, ok in enumerate(inside):
        run = run + 1 if ok else 0
        if run >= needed:
            return index * sample_period_s
    return float('nan')


def _settling_index(error: np.ndarray, band: float) -> Optional[int]:
    outside = np.flatnonzero(np.abs(error) > band)
    if outside.size == 0:
        return 0
    if outside[-1] == len(error) - 1:
        return None
    return int(outside[-1]) + 1


def _transitions(reference: np.ndarray, min_step_rad: float) -> List[Tuple[int, int]]:
    """(first, last) sample of each reference transition on one axis.

    A transition is a maximal run of samples where the reference changes (Δr ≠ 0) with at
    least one change larger than ``min_step_rad``: a jump is one sample, a shaped step
    (a smooth rise over a few ms) is one transition too.
    """
    delta = np.diff(reference)
    moving = np.concatenate([[False], delta != 0])
    runs, start = [], None
    for index, flag in enumerate(np.append(moving, False)):
        if flag and start is None:
            start = index
        elif not flag and start is not None:
            if np.max(np.abs(delta[start - 1:index - 1])) > min_step_rad:
                runs.append((start, index - 1))
            start = None
    return runs


def step_responses(reference_rad: np.ndarray, truth_rad: np.ndarray, sample_period_s: float,
                   tolerance: float = 0.03, min_step_rad: float = URAD,
                   on_target_tolerance_rad: float = 2 * URAD, on_target_dwell_s: float = 0.005
                   ) -> List[StepMetrics]:
    """Metrics of every reference step (a transition of more than ``min_step_rad``).

    ``reference_rad`` and ``truth_rad`` are (N, 2) at the same steps, sample k at k·Ts.
    Times are measured from the first sample of the transition (the reference starts to
    move); the error band is ``tolerance`` × |step| around the new level; each step's segment
    runs to the next transition on either axis or to the end of the record.
    """
    reference_rad = np.asarray(reference_rad, dtype=float)
    truth_rad = np.asarray(truth_rad, dtype=float)
    found = sorted((first, last, axis) for axis in range(2)
                   for first, last in _transitions(reference_rad[:, axis], min_step_rad))
    starts = [first for first, _, _ in found] + [len(reference_rad)]
    results = []
    for index, (first, last, axis) in enumerate(found):
        end = next((s for s in starts[index + 1:] if s > first), len(reference_rad))
        jump = reference_rad[last, axis] - reference_rad[first - 1, axis]
        other = 1 - axis
        final = reference_rad[last, axis]
        error = truth_rad[first:end, axis] - final
        if jump == 0:
            # Back to its start level (a pulse): no size for the band or the overshoot to be
            # relative to, so no value (the summary line says so).
            settle, overshoot = None, float('nan')
        else:
            settle = _settling_index(error, tolerance * abs(jump))
            overshoot = max(0.0, float(np.max(np.sign(jump) * error)) / abs(jump) * 100.0)
        cross = float(np.max(np.abs(truth_rad[first:end, other]
                                    - reference_rad[first:end, other])))
        results.append(StepMetrics(
            axis='xy'[axis], time_s=first * sample_period_s, amplitude_urad=jump / URAD,
            settling_time_s=(settle * sample_period_s if settle is not None
                             else float('nan')),
            overshoot_percent=overshoot, cross_axis_peak_urad=cross / URAD,
            on_target_time_s=on_target_time(error, sample_period_s,
                                            on_target_tolerance_rad, on_target_dwell_s)))
    return results


# -- staircase -----------------------------------------------------------------------------

@dataclass(frozen=True)
class Stair:
    """One stair: its reference level, and the output's mean and std over its second half."""

    reference_urad: float
    mean_urad: float
    std_urad: float
    rise_urad: float          # mean − previous stair's mean (NaN for the first)
    resolved: bool            # by the suite's convention (False for the first)


@dataclass(frozen=True)
class StaircaseMetrics:
    """All stairs of one axis; ``resolved`` when every stair after the first is."""

    axis: str
    step_urad: float
    stairs: List[Stair] = field(default_factory=list)

    @property
    def resolved(self) -> bool:
        return len(self.stairs) > 1 and all(s.resolved for s in self.stairs[1:])


def staircase(reference_rad: np.ndarray, output_rad: np.ndarray,
              min_step_rad: float = 1e-7) -> List[StaircaseMetrics]:
    """Resolution of the staircase on every axis whose reference steps.

    Stairs are the runs of constant reference; the step size is the median reference rise.
    """
    results = []
    reference_rad = np.asarray(reference_rad, dtype=float)
    output_rad = np.asarray(output_rad, dtype=float)
    for axis in range(2):
        changes = _reference_changes(reference_rad[:, axis], min_step_rad)
        if changes.size == 0:
            continue
        bounds = [0, *changes.tolist(), len(reference_rad)]
        step = float(np.median(reference_rad[changes, axis]
                               - reference_rad[changes - 1, axis]))
        stairs, previous = [], None
        for start, end in zip(bounds[:-1], bounds[1:], strict=True):
            half = output_rad[(start + end) // 2:end, axis]
            mean, std = float(np.mean(half)), float(np.std(half))
            rise = mean - previous if previous is not None else float('nan')
            resolved = (previous is not None and abs(rise - step) <= 0.3 * abs(step)
                        and std < 0.5 * abs(step))
            stairs.append(Stair(reference_rad[start, axis] / URAD, mean / URAD, std / URAD,
                                rise / URAD, bool(resolved)))
            previous = mean
        results.append(StaircaseMetrics('xy'[axis], step / URAD, stairs))
    return results


# -- hysteresis loops ----------------------------------------------------------------------

@dataclass(frozen=True)
class LoopMetrics:
    """The hysteresis loop of tilt against control signal over the last full input cycle."""

    axis: str
    input_amplitude_v: float
    gap_urad: float
    ratio: float


def last_cycle(signal: np.ndarray) -> slice:
    """The samples of the last full cycle of ``signal``, between its last three turns.

    Turning points are where the sign of the non-zero increments changes.
    """
    diffs = np.diff(signal)
    moving = np.flatnonzero(diffs != 0)
    signs = np.sign(diffs[moving])
    turns = moving[np.flatnonzero(np.diff(signs) != 0) + 1]
    if turns.size < 3:
        raise ValueError('no full input cycle in the record')
    return slice(int(turns[-3]), int(turns[-1]) + 1)


def hysteresis_loops(u_v: np.ndarray, theta_rad: np.ndarray,
                     min_amplitude_v: float = 1e-3) -> List[LoopMetrics]:
    """Loops of θ(k+1) against u(k) on every axis whose input cycles.

    u(k) is the control signal applied over step k and θ(k+1) the tilt it produced, so the
    one-sample delay of the loop does not show up as hysteresis.
    """
    u_v = np.asarray(u_v, dtype=float)[:-1]
    theta_rad = np.asarray(theta_rad, dtype=float)[1:]
    results = []
    for axis in range(2):
        if np.ptp(u_v[:, axis]) < 2 * min_amplitude_v:
            continue
        try:
            cycle = last_cycle(u_v[:, axis])
        except ValueError:
            continue
        gap, ratio = loop_ratio(u_v[cycle, axis], theta_rad[cycle, axis])
        results.append(LoopMetrics('xy'[axis], float(np.ptp(u_v[cycle, axis]) / 2),
                                   gap / URAD, ratio))
    return results


# -- frequency response --------------------------------------------------------------------

@dataclass
class FrequencyResponse:
    """Estimated response of one path (output axis, input axis) at DFT bins.

    ``response`` is θ/u [rad/V] (complex) at ``frequency_hz``.
    """

    path: str
    frequency_hz: np.ndarray
    response: np.ndarray


def excited_segments(u_v: np.ndarray) -> List[Tuple[int, slice]]:
    """(input axis, samples) of each excitation segment: x first, then y from its start."""
    active = [np.flatnonzero(np.abs(u_v[:, axis]) > 0) for axis in range(2)]
    segments = []
    if active[0].size and active[1].size and active[1][0] > active[0][-1]:
        return [(0, slice(0, int(active[1][0]))), (1, slice(int(active[1][0]), len(u_v)))]
    for axis in range(2):
        if active[axis].size:
            segments.append((axis, slice(0, len(u_v))))
    if len(segments) > 1:
        raise ValueError('both inputs are excited at once: the paths cannot be separated')
    return segments


def frequency_responses(u_v: np.ndarray, theta_rad: np.ndarray, sample_period_s: float,
                        band_hz: Tuple[float, float]) -> Dict[str, FrequencyResponse]:
    """Estimate every excited path's response from a sweep: Θ(f) / U(f) at DFT bins.

    u(k) is the control signal of step k and θ(k) the tilt at step k (so the estimate is
    the sampled plant, one-sample delay included, like Eq. 27 discretised). With the
    response decayed by the end of each segment, the DFT ratio of a noise-free record is the
    exact frequency response at the bins. Bins where |U| is under 1 % of its peak in the band
    are dropped.
    """
    u_v = np.asarray(u_v, dtype=float)
    theta_rad = np.asarray(theta_rad, dtype=float)
    results = {}
    for axis, segment in excited_segments(u_v):
        u = u_v[segment, axis]
        frequency = np.fft.rfftfreq(len(u), sample_period_s)
        spectrum_u = np.fft.rfft(u)
        in_band = (frequency >= band_hz[0]) & (frequency <= band_hz[1])
        strong = in_band & (np.abs(spectrum_u) >= 0.01 * np.max(np.abs(spectrum_u[in_band])))
        for out in range(2):
            spectrum_y = np.fft.rfft(theta_rad[segment, out])
            path = 'xy'[out] + 'xy'[axis]
            results[path] = FrequencyResponse(path, frequency[strong],
                                              spectrum_y[strong] / spectrum_u[strong])
    return results


def compare_with_eq27(estimate: FrequencyResponse, sample_period_s: float,
                      exclude_hz: Sequence[float] = ()) -> Tuple[float, float]:
    """(max |Δ magnitude| [dB], max |Δ phase| [deg]) of ``estimate`` against Eq. 27.

    Bins inside the ``exclude_hz`` interval [low, high] (the resonance) are left out.
    """
    keep = np.ones(estimate.frequency_hz.shape, dtype=bool)
    if len(exclude_hz) == 2:
        keep &= ~((estimate.frequency_hz >= exclude_hz[0])
                  & (estimate.frequency_hz <= exclude_hz[1]))
    model = eq27_discrete_response(estimate.path, estimate.frequency_hz[keep], sample_period_s)
    ratio = estimate.response[keep] / model
    return (float(np.max(np.abs(20 * np.log10(np.abs(ratio))))),
            float(np.max(np.abs(np.degrees(np.angle(ratio))))))
