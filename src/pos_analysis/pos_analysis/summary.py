"""The summary of a run, computed from its recording alone (ROS-free).

:func:`analyse_recording` reads a recording in blocks of steps (:mod:`pos_analysis.signals`)
and computes its summary and the traces its plots are drawn from (:class:`RunTraces`: min/max
envelopes, :mod:`pos_analysis.envelope`) in memory that does not grow with the run's length
— except for the whole-record metrics (step responses, staircases, hysteresis loops,
frequency responses: :data:`WHOLE_RECORD_METRICS`), which are defined over the whole
record and, when an experiment asks for one, keep the four aligned signals (64 bytes a
step). :func:`~pos_analysis.run_data.load_run` decodes a recording into step-aligned arrays
(:class:`~pos_analysis.run_data.RunData`) all in memory; :func:`summarize` computes the
metrics an experiment asks for (:mod:`pos_analysis.settings`) from those, and
:func:`format_summary` prints them. Both give the same numbers.
"""

from dataclasses import dataclass, field
from typing import Callable, Dict, List, Optional, Tuple

import numpy as np

from pos_analysis.deadline import DeadlineAccumulator, DeadlineStats, deadline_columns
from pos_analysis.envelope import Envelope, Raster
from pos_analysis.run_data import (SIGNAL_ROWS, RunData, load_run, load_signals,
                                   recorded_parameter_changes, signal_rows)
from pos_analysis.run_data import aligned_blocks as _aligned_blocks
from pos_analysis.run_data import paced_times as _paced_times  # noqa: F401 (its old home)
from pos_analysis.run_data import run_header as _header
from pos_analysis.signals import BLOCK_ROWS, Block, RecordingSignals
from pos_stage_model.units import URAD
from pos_analysis.metrics import (AxisErrorStats, FrequencyResponse, LoopMetrics,
                                    StaircaseMetrics, StepMetrics, TrackingAccumulator,
                                    compare_with_eq27, frequency_responses, hysteresis_loops,
                                    staircase, step_responses, tracking_error_stats)

__all__ = ['RunData', 'RunSummary', 'RunTraces', 'WHOLE_RECORD_METRICS', 'load_run',
           'load_signals', 'signal_rows', 'SIGNAL_ROWS', 'recorded_parameter_changes',
           'summarize', 'analyse_recording', 'format_summary']

WHOLE_RECORD_METRICS = ('step_response', 'staircase', 'hysteresis_loop', 'frequency_response')
"""Metrics defined over the whole record (a step's segment runs to the next step, a stair's
to the next stair, the loop is the last full input cycle, the response a DFT over each
excitation segment): asking for one keeps the aligned signals in memory."""

@dataclass
class RunSummary:
    """What a run did, from its bag."""

    bag: str
    steps: int
    sample_period_s: float
    window_s: Tuple[float, float]
    errors: Dict[str, AxisErrorStats]
    topic_counts: Dict[str, int]
    step_metrics: List[StepMetrics] = field(default_factory=list)
    staircases: List[StaircaseMetrics] = field(default_factory=list)
    loops: List[LoopMetrics] = field(default_factory=list)
    responses: Dict[str, FrequencyResponse] = field(default_factory=dict)
    response_deviation: Dict[str, Tuple[float, float]] = field(default_factory=dict)
    metrics: Dict[str, dict] = field(default_factory=dict)
    wall_time_s: Optional[float] = None
    real_time_factor: Optional[float] = None
    processes: Dict[str, Dict[str, float]] = field(default_factory=dict)
    parameter_changes: List[Tuple[int, str, str]] = field(default_factory=list)
    foreign: Dict[str, int] = field(default_factory=dict)
    rejected: Dict[str, Dict[str, int]] = field(default_factory=dict)
    notes: list = field(default_factory=list)
    deadline: Optional[DeadlineStats] = None
    paced_wall_s: Optional[float] = None
    paced_start_delay_s: Optional[float] = None

    def as_dict(self) -> dict:
        result = {
            'bag': self.bag, 'steps': self.steps, 'sample_period_s': self.sample_period_s,
            'simulated_time_s': self.steps * self.sample_period_s,
            'window_s': list(self.window_s),
            'tracking_error_urad': {axis: {'max_abs': s.max_abs_urad, 'rms': s.rms_urad,
                                           'samples': s.samples}
                                    for axis, s in self.errors.items()},
        }
        if self.step_metrics:
            result['step_response'] = [vars(s).copy() for s in self.step_metrics]
        if self.staircases:
            result['staircase'] = [{'axis': s.axis, 'step_urad': s.step_urad,
                                    'resolved': s.resolved,
                                    'stairs': [vars(stair).copy() for stair in s.stairs]}
                                   for s in self.staircases]
        if self.loops:
            result['hysteresis_loop'] = [vars(loop).copy() for loop in self.loops]
        if self.response_deviation:
            result['frequency_response_vs_eq27'] = {
                path: {'max_magnitude_error_db': db, 'max_phase_error_deg': deg}
                for path, (db, deg) in self.response_deviation.items()}
        result.update({'topic_counts': dict(self.topic_counts),
                       'wall_time_s': self.wall_time_s,
                       'real_time_factor': self.real_time_factor,
                       'processes': {name: dict(usage) for name, usage in self.processes.items()},
                       'parameter_changes': [{'step': step, 'node': node, 'change': text}
                                             for step, node, text in self.parameter_changes],
                       'foreign_messages': dict(self.foreign),
                       'rejected_inputs': {node: dict(kinds)
                                           for node, kinds in self.rejected.items()},
                       'notes': list(self.notes)})
        if self.paced_wall_s is not None:     # real-time runs only: lockstep's unchanged
            result['paced_wall_s'] = self.paced_wall_s
            result['paced_start_delay_s'] = self.paced_start_delay_s
        if self.deadline is not None:
            result['deadline'] = {
                'steps': self.deadline.steps, 'p50_late_us': self.deadline.p50_late_us,
                'p99_late_us': self.deadline.p99_late_us,
                'p999_late_us': self.deadline.p999_late_us,
                'max_late_us': self.deadline.max_late_us, 'missed': self.deadline.missed,
                'missed_ppm': self.deadline.missed_ppm,
                'longest_missed_run': self.deadline.longest_missed_run}
            if self.deadline.p50_io_us is not None:     # absent in older recordings
                result['deadline'].update(p50_io_us=self.deadline.p50_io_us,
                                          p999_io_us=self.deadline.p999_io_us,
                                          max_io_us=self.deadline.max_io_us)
        return _plain(result)


def _plain(value):
    """YAML-safe copy: numpy scalars to Python, NaN kept as float."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    return value


def recorded_window(window_s: Tuple[float, float], steps: np.ndarray,
                    sample_period_s: float) -> Tuple[float, float]:
    """``window_s`` [s] cut to the recorded run (a 2 s run summarised with the default
    [1, 4] s window reports [1, 2] s, as it computes), or, if nothing of it was recorded,
    the default window of the recorded length, [min(1, T/4), T].

    The recorded length T is the run's nominal one, (last of ``steps`` + 1) × Ts (a 4 s
    run's steps are 0 … 39999: it ends at 4 s, not at its last sample's 3.9999 s); the
    window is inclusive, so it holds the same samples either way.
    """
    end_s = (float(steps[-1]) + 1) * sample_period_s if len(steps) else 0.0
    start, end = float(window_s[0]), min(float(window_s[1]), end_s)
    if start >= end:
        start, end = min(1.0, end_s / 4), end_s
    return start, end


def _run_summary(data: RunData, window_s, errors, metrics) -> RunSummary:
    return RunSummary(data.bag, data.truth_steps, data.sample_period_s, tuple(window_s),
                      errors, data.topic_counts, metrics=metrics,
                      wall_time_s=data.wall_time_s, real_time_factor=data.real_time_factor,
                      processes={name: dict(usage) for name, usage in data.processes.items()},
                      parameter_changes=list(data.parameter_changes),
                      foreign=dict(data.foreign), rejected=dict(data.rejected),
                      deadline=data.deadline, paced_wall_s=data.paced_wall_s,
                      paced_start_delay_s=data.paced_start_delay_s)


def _whole_record_metrics(summary: RunSummary, data: RunData, metrics: Dict[str, dict]
                          ) -> None:
    """The :data:`WHOLE_RECORD_METRICS` ``metrics`` asks for, into ``summary``."""
    ts = data.sample_period_s
    if 'step_response' in metrics:
        s = metrics['step_response']
        summary.step_metrics = step_responses(
            data.reference_rad, data.truth_rad, ts, tolerance=s['tolerance'],
            min_step_rad=s['min_step_urad'] * URAD,
            on_target_tolerance_rad=s['on_target_tolerance_urad'] * URAD,
            on_target_dwell_s=s['on_target_dwell_s'])
    if 'staircase' in metrics:
        summary.staircases = staircase(data.reference_rad, data.truth_rad,
                                       metrics['staircase']['min_step_urad'] * URAD)
    if 'hysteresis_loop' in metrics:
        summary.loops = hysteresis_loops(data.u_v, data.truth_rad)
    if 'frequency_response' in metrics:
        s = metrics['frequency_response']
        summary.responses = frequency_responses(data.u_v, data.truth_rad, ts, s['band_hz'])
        summary.response_deviation = {
            path: compare_with_eq27(response, ts, s['exclude_hz'])
            for path, response in summary.responses.items()}


def summarize(data: RunData, window_s: Tuple[float, float],
              metrics: Optional[Dict[str, dict]] = None) -> RunSummary:
    """Compute ``metrics`` (default: tracking only) from ``data`` (all in memory;
    :func:`analyse_recording` gives the same numbers from a recording read in blocks)."""
    metrics = metrics or {'tracking': {}}
    window_s = recorded_window(window_s, data.steps, data.sample_period_s)
    errors = tracking_error_stats(data.steps, data.truth_rad, data.reference_rad,
                                  data.sample_period_s, window_s)
    summary = _run_summary(data, window_s, errors, metrics)
    _whole_record_metrics(summary, data, metrics)
    return summary


TRACE_CHANNELS = ('truth_rad', 'reference_rad', 'measured_rad', 'u_v', 'error_rad')
"""The aligned signals a run's plots draw, two channels (x, y) each, in
:attr:`RunTraces.signals`; ``error_rad`` = truth − reference."""


@dataclass
class RunTraces:
    """What a run's plots draw, decimated by min/max envelopes (:mod:`pos_analysis.envelope`).

    Attributes
    ----------
    signals : Envelope
        :data:`TRACE_CHANNELS` (x, y each, [rad] and [V]) over the aligned steps.
    estimates : Envelope or None
        MVSTC's parameter estimates (:attr:`estimate_layout`, µrad and V) and, last, the
        covariance trace, over the diagnostics' steps (None for other laws).
    data : RunData or None
        The whole record, kept only when a whole-record metric was asked for (its plots
        zoom into it: steps, hysteresis loops).
    paths : dict
        ``truth_rad`` and ``reference_rad`` as paths (θy against θx):
        :class:`~pos_analysis.envelope.Raster` of the cells they passed through.
    """

    sample_period_s: float
    signals: Envelope
    estimates: Optional[Envelope] = None
    estimate_layout: str = ''
    data: Optional[RunData] = None
    paths: Dict[str, Raster] = field(default_factory=lambda: {
        'truth_rad': Raster(), 'reference_rad': Raster()})

    def channel(self, name: str) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t [s], low, high) of ``name`` (:data:`TRACE_CHANNELS`), low and high (columns, 2)."""
        t, low, high = self.signals.columns(self.sample_period_s)
        at = 2 * TRACE_CHANNELS.index(name)
        return t, low[:, at:at + 2], high[:, at:at + 2]

    def add(self, block: Block) -> None:
        """Aligned rows (:data:`~pos_analysis.run_data.ALIGNED` names)."""
        self.signals.add(block.steps, np.column_stack(
            [block[name] for name in TRACE_CHANNELS[:-1]]
            + [block['truth_rad'] - block['reference_rad']]))
        for name, path in self.paths.items():
            path.add(block[name])

    @classmethod
    def of(cls, data: RunData) -> 'RunTraces':
        """The traces of a run all in memory."""
        traces = cls(data.sample_period_s, Envelope(2 * len(TRACE_CHANNELS)),
                     data=data, estimate_layout=data.estimate_layout)
        traces.add(Block('joined', data.steps, {name: getattr(data, name)
                                                for name in TRACE_CHANNELS[:-1]}))
        if data.estimates is not None:
            traces.estimates = Envelope(data.estimates.shape[1] + 1)
            traces.estimates.add(data.estimate_steps, np.column_stack(
                [data.estimates, data.covariance_trace]))
        return traces


def analyse_recording(path, window_s: Tuple[float, float],
                      metrics: Optional[Dict[str, dict]] = None,
                      progress: Optional[Callable[[int, Optional[int]], None]] = None,
                      block_rows: int = BLOCK_ROWS) -> Tuple[RunSummary, RunTraces]:
    """The summary of the recording at ``path`` (as :func:`summarize` of :func:`load_run`
    gives it) and its plots' traces, read in blocks of ``block_rows`` steps.

    Memory does not grow with the run's length (about two blocks per table, the
    envelopes, and the lateness on disk: :class:`~pos_analysis.deadline.DeadlineAccumulator`),
    unless ``metrics`` asks for a whole-record metric (:data:`WHOLE_RECORD_METRICS`). The
    tracking error's window is ``window_s`` cut to the recorded run
    (:func:`recorded_window`); when none of it was recorded, the recording is read a second
    time for the default window.

    Raises
    ------
    BagError
        The recording is missing, truncated before any data, or corrupted.
    """
    metrics = metrics or {'tracking': {}}
    whole = any(name in metrics for name in WHOLE_RECORD_METRICS)
    signals = RecordingSignals()
    traces = RunTraces(0.0, Envelope(2 * len(TRACE_CHANNELS)))
    tracking: Optional[TrackingAccumulator] = None
    parts: Dict[str, List[np.ndarray]] = {}
    last_step = -1
    with DeadlineAccumulator() as deadline:
        for block in _aligned_blocks(path, signals, progress, block_rows):
            if block.table == 'joined':
                if tracking is None:                  # Ts is known with the first blocks
                    tracking = TrackingAccumulator(signals.sample_period_s, window_s)
                tracking.add(block.steps, block['truth_rad'], block['reference_rad'])
                traces.add(block)
                last_step = int(block.steps[-1])
                if whole:
                    for name, values in (('steps', block.steps), *block.columns.items()):
                        parts.setdefault(name, []).append(values)
            elif block.table == 'diagnostics' and block['parameters'].shape[1] > 0:
                if traces.estimates is None:
                    traces.estimates = Envelope(block['parameters'].shape[1] + 1)
                traces.estimates.add(block.steps, np.column_stack(
                    [block['parameters'], block['covariance_trace'][:, :1]]))
            elif block.table == 'deadline':
                deadline.add(*deadline_columns(block))
        stats = deadline.result() if deadline.steps else None
    ts = float(signals.sample_period_s)
    traces.sample_period_s = ts
    traces.estimate_layout = signals.parameter_layout
    steps = np.asarray([last_step] if last_step >= 0 else [], dtype=np.int64)
    window = recorded_window(window_s, steps, ts)
    if tracking is None:
        errors = TrackingAccumulator(ts, window).result()
    elif float(window_s[0]) >= min(float(window_s[1]), (last_step + 1) * ts):
        # None of the window was recorded: the default window, from a second reading.
        tracking = TrackingAccumulator(ts, window)
        for block in _aligned_blocks(path, RecordingSignals(), None, block_rows):
            if block.table == 'joined':
                tracking.add(block.steps, block['truth_rad'], block['reference_rad'])
        errors = tracking.result()
    else:
        errors = tracking.result()
    arrays = {name: np.concatenate(values) for name, values in parts.items()}
    header = _header(path, signals, deadline=stats, **{
        name: arrays.get(name, np.zeros((0, 2))) for name in
        ('truth_rad', 'measured_rad', 'reference_rad', 'u_v')},
        steps=arrays.get('steps', np.zeros(0, dtype=np.int64)))
    summary = _run_summary(header, window, errors, metrics)
    for table in signals.tables():
        if table.late:
            summary.notes.append(f'LATE          {table.name}: {table.late} row(s) recorded more '
                                 f'than {block_rows} steps after their step was read: not '
                                 'analysed (the first of each step was)')
    if whole:
        _whole_record_metrics(summary, header, metrics)
        traces.data = header
    return summary, traces


def _format_metrics(summary: RunSummary) -> List[str]:
    lines = []
    for s in summary.step_metrics:
        if s.back_to_start:
            relative = 'back to its start level: no settling or overshoot (relative to size 0)'
        else:
            relative = (f'settling (3 %) {s.settling_time_s * 1e3:.2f} ms, overshoot '
                        f'{s.overshoot_percent:.1f} %')
        lines.append(
            f'step {s.axis}        {s.amplitude_urad:+.1f} urad at t = {s.time_s:g} s: '
            f'{relative}, on target {s.on_target_time_s * 1e3:.2f} ms, '
            f'cross-axis peak {s.cross_axis_peak_urad:.2f} urad')
    for s in summary.staircases:
        rises = ', '.join(f'{stair.rise_urad:.2f}' for stair in s.stairs[1:])
        worst = max((stair.std_urad for stair in s.stairs[1:]), default=float('nan'))
        lines.append(f'staircase {s.axis}   {len(s.stairs) - 1} stairs of {s.step_urad:g} urad: '
                     f"{'RESOLVED' if s.resolved else 'NOT resolved'} (rises {rises} urad; "
                     f'largest stair std {worst:.2f} urad)')
    for loop in summary.loops:
        lines.append(f'hysteresis {loop.axis}  u amplitude {loop.input_amplitude_v:.2f} V: loop '
                     f'width {loop.gap_urad:.1f} urad, ratio {100 * loop.ratio:.2f} %')
    if summary.responses:
        band = summary.metrics['frequency_response']
        lines.append(f"frequency     response vs Eq. 27 (ZOH), {band['band_hz'][0]:g}-"
                     f"{band['band_hz'][1]:g} Hz without {band['exclude_hz'][0]:g}-"
                     f"{band['exclude_hz'][1]:g} Hz:")
        for path, (db, deg) in sorted(summary.response_deviation.items()):
            response = summary.responses[path]
            peak = response.frequency_hz[np.argmax(np.abs(response.response))]
            lines.append(f'  G{path}         max |error| {db:.2f} dB, {deg:.2f} deg; '
                         f'peak at {peak:.1f} Hz')
    return lines


def format_summary(summary: RunSummary) -> str:
    """Human-readable summary table."""
    lines = [
        f'recording     {summary.bag}',
        f'steps         {summary.steps} ({summary.steps * summary.sample_period_s:g} s '
        f'simulated at Ts = {summary.sample_period_s:g} s)',
        f'error window  t in [{summary.window_s[0]:g}, {summary.window_s[1]:g}] s '
        '(true tilt - reference)',
    ]
    for axis, stats in summary.errors.items():
        lines.append(f'theta_{axis}       max |e| = {stats.max_abs_urad:8.3f} urad   '
                     f'rms = {stats.rms_urad:8.3f} urad   ({stats.samples} samples)')
    lines.extend(_format_metrics(summary))
    for step, node, text in summary.parameter_changes:
        lines.append(f'live change   {node} from step {step} (t = '
                     f'{step * summary.sample_period_s:g} s): {text}')
    if summary.wall_time_s is not None:
        lines.append(f'wall time     {summary.wall_time_s:.1f} s   real-time factor '
                     f'{summary.real_time_factor:.3f}')
    if summary.paced_wall_s is not None:
        lines.append(f'paced wall    {summary.paced_wall_s:.4f} s from step 0\'s deadline to the '
                     f'end of the last step (real-time factor '
                     f'{summary.steps * summary.sample_period_s / summary.paced_wall_s:.4f}); '
                     f'step 0 {summary.paced_start_delay_s:.3f} s after the start signal')
    deadline = summary.deadline
    if deadline is not None:
        lines.append(f'deadline      lateness p50 {deadline.p50_late_us:.2f} us, p99 '
                     f'{deadline.p99_late_us:.1f} us, p99.9 {deadline.p999_late_us:.1f} us, max '
                     f'{deadline.max_late_us:.1f} us; missed {deadline.missed} of '
                     f'{deadline.steps} steps ({deadline.missed_ppm:.0f} ppm), longest run '
                     f'{deadline.longest_missed_run}')
        if deadline.p50_io_us is not None:
            lines.append(f'I/O latency   p50 {deadline.p50_io_us:.2f} us, p99.9 '
                         f'{deadline.p999_io_us:.1f} us, max {deadline.max_io_us:.1f} us '
                         '(sensors read to drive written)')
    if summary.processes:
        lines.append('processes     ' + '; '.join(
            f"{name} {1e6 * u['cpu_time_s'] / max(summary.steps, 1):.0f} us cpu/step, "
            f"{u['peak_rss_bytes'] / 2**20:.0f} MiB" for name, u in summary.processes.items()))
    lines.append('messages      ' + ', '.join(f'{topic} {count}'
                                              for topic, count in sorted(
                                                  summary.topic_counts.items())))
    for topic, count in sorted(summary.foreign.items()):
        lines.append(f'FOREIGN       {topic}: {count} message(s) from outside this run (a '
                     'stranger, a replay, another experiment): recorded, not analysed')
    if summary.rejected:
        lines.append('REJECTED      ' + '; '.join(
            f'{node}: ' + ', '.join(f'{kind} {count}' for kind, count in sorted(kinds.items()))
            for node, kinds in sorted(summary.rejected.items()))
            + ' (inputs refused; the events say why)')
    lines.extend(summary.notes)
    return '\n'.join(lines)
