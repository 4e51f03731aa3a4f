"""The summary of a run, computed from its recording alone (ROS-free).

:func:`load_run` decodes a bag into step-aligned arrays (:class:`RunData`);
:func:`summarize` computes the metrics an experiment asks for (:mod:`pos_analysis.settings`)
and :func:`format_summary` prints them.
"""

from dataclasses import dataclass, field
from typing import Dict, Iterable, List, Optional, Tuple

import numpy as np

from pos_analysis.deadline import (PACED_RUN_EVENT, DeadlineStats, deadline_stats,
                                   paced_run_times)
from pos_analysis.signals import read_signals
from pos_common.live_changes import PARAMETER_CHANGE
from pos_common.topic_names import EVENTS, suite_topic
from pos_recording.bag import BagReader
from pos_stage_model.units import URAD
from pos_analysis.metrics import (AxisErrorStats, FrequencyResponse, LoopMetrics,
                                    StaircaseMetrics, StepMetrics, compare_with_eq27,
                                    frequency_responses, hysteresis_loops, staircase,
                                    step_responses, tracking_error_stats)

__all__ = ['RunData', 'RunSummary', 'load_run', 'load_signals', 'summarize', 'format_summary']


@dataclass
class RunData:
    """A recording as arrays over the steps that have truth, reference and command (SI).

    Attributes
    ----------
    steps : (N,) int
    truth_rad, measured_rad, reference_rad, u_v : (N, 2)
        True tilt, measured tilt, reference r(k) and the command u(k) of step k.
    sample_period_s : float
    topic_counts : dict
        Messages per topic in the bag.
    """

    bag: str
    steps: np.ndarray
    truth_rad: np.ndarray
    measured_rad: np.ndarray
    reference_rad: np.ndarray
    u_v: np.ndarray
    sample_period_s: float
    topic_counts: Dict[str, int]
    truth_steps: int = 0
    wall_time_s: Optional[float] = None        # from the orchestrator's result status
    real_time_factor: Optional[float] = None
    estimate_steps: Optional[np.ndarray] = None  # MVSTC diagnostics (empty for other laws)
    estimates: Optional[np.ndarray] = None       # (M, P) parameter estimates, µrad and V
    estimate_layout: str = ''
    covariance_trace: Optional[np.ndarray] = None
    processes: Dict[str, Dict[str, float]] = field(default_factory=dict)
    """Per reporting node (its name without the leading /): cpu_time_s, peak_rss_bytes,
    wall_time_s and steps of its last FINISHED status."""
    parameter_changes: List[Tuple[int, str, str]] = field(default_factory=list)
    """(step it applies from, node, change) of every live parameter change."""
    foreign: Dict[str, int] = field(default_factory=dict)
    """Messages per topic from outside the run (recorded, not analysed)."""
    rejected: Dict[str, Dict[str, int]] = field(default_factory=dict)
    """Inputs each node refused, by kind."""
    deadline: Optional[DeadlineStats] = None
    """A real-time run's deadline statistics (None for lockstep runs)."""
    paced_wall_s: Optional[float] = None
    """A real-time run's wall time from step 0's deadline to the end of its last step [s]."""
    paced_start_delay_s: Optional[float] = None
    """… and from the start signal to step 0's deadline (the first reference awaited) [s]."""

    @property
    def time_s(self) -> np.ndarray:
        return self.steps * self.sample_period_s


def load_run(path, progress=None) -> RunData:
    """Truth, measurement, reference and command of the recording at ``path``, aligned on
    the steps that have all four (:func:`pos_analysis.signals.read_signals`).

    ``progress(done, total)``, if given, is called while the recording is read.

    Raises
    ------
    BagError
        The recording is missing, truncated before any data, or corrupted.
    """
    signals = read_signals(path, progress)
    tables = (signals.truth, signals.reference, signals.measurement, signals.command)
    steps = signals.truth.steps
    for table in tables[1:]:
        steps = np.intersect1d(steps, table.steps)

    def pick(table, column):
        if not len(table):
            return np.zeros((0, 2))
        _, index, _ = np.intersect1d(table.steps, steps, assume_unique=True,
                                     return_indices=True)
        return table[column][index]

    diagnostics = signals.diagnostics
    estimated = bool(len(diagnostics)) and diagnostics['parameters'].shape[1] > 0
    result = signals.result
    return RunData(str(BagReader(path).path), steps, pick(signals.truth, 'theta'),
                   pick(signals.measurement, 'measured'),
                   pick(signals.reference, 'reference'), pick(signals.command, 'u'),
                   float(signals.sample_period_s), signals.topic_counts,
                   int(len(signals.truth)),
                   result.wall_time_s if result else None,
                   result.real_time_factor if result else None,
                   diagnostics.steps if estimated else None,
                   diagnostics['parameters'] if estimated else None,
                   signals.parameter_layout,
                   diagnostics['covariance_trace'][:, 0] if estimated else None,
                   {suite_topic(reporter, signals.namespace).lstrip('/'): {
                       'cpu_time_s': float(m.cpu_time_s),
                       'peak_rss_bytes': int(m.peak_rss_bytes),
                       'wall_time_s': float(m.wall_time_s), 'steps': int(m.step)}
                    for reporter, m in sorted(signals.finished.items())},
                   recorded_parameter_changes(path, signals.run_token or None),
                   dict(signals.foreign), dict(signals.rejected),
                   _deadline(signals.deadline), *(_paced_times(path, signals.run_token or None)
                                                  or (None, None)))


def _deadline(table) -> Optional[DeadlineStats]:
    """The deadline statistics of a real-time run's steps, None without any."""
    if not len(table):
        return None
    return deadline_stats(table['lateness_ns'][:, 0].astype(np.int64),
                          table['missed'][:, 0] != 0)


def _paced_times(path, run_token: Optional[int]) -> Optional[Tuple[float, float]]:
    """(paced wall time, start delay) [s] from the loop node's ``paced_run_done`` event."""
    for item in BagReader(path).messages([EVENTS]):
        event = item.message
        if event.code == PACED_RUN_EVENT and (run_token is None
                                             or int(event.run_token) == run_token):
            return paced_run_times(event.text)
    return None


def recorded_parameter_changes(path, run_token: Optional[int] = None
                               ) -> List[Tuple[int, str, str]]:
    """(step, node, text) of the recording's ``parameter_change`` events in step order
    (:mod:`pos_common.live_changes`); with ``run_token``, that run's only."""
    changes = []
    reader = BagReader(path)
    for item in reader.messages([EVENTS]):
        event = item.message
        if event.code == PARAMETER_CHANGE and (run_token is None
                                               or int(event.run_token) == run_token):
            # A namespaced run's node names, mapped back as its topics are.
            changes.append((int(event.step), suite_topic(event.source, reader.namespace),
                            event.text))
    return sorted(changes, key=lambda change: change[0])


def load_signals(path, topics: Optional[Iterable[str]] = None) -> Dict[str, np.ndarray]:
    """Every number of the per-step signals of a recording, step by step (float64).

    ``truth``, ``measurement``, ``command`` and ``diagnostics``: one row per step in step
    order — the step, then the fields of the per-step message (PlantTruth, TiltMeasurement
    with the raw sensor readings, DriveCommand, ControllerDiagnostics) in definition order,
    booleans as 0/1, arrays flattened in place. The same whether the recording holds sample
    blocks or per-step messages, so two recordings with equal arrays hold the same numbers
    bit for bit, whatever the message layout (``tools/fingerprint.py``). ``topics`` limits
    the reading to those topics.
    """
    s = read_signals(path, topics=topics)

    def rows(table, names):
        if not len(table):
            return np.zeros((0, 1))
        return np.column_stack([table.steps.astype(np.float64)]
                               + [table[name] for name in names])

    command = s.command
    diagnostics = s.diagnostics
    diagnostic_rows = np.zeros((0, 1))
    if len(diagnostics):
        at = np.searchsorted(command.steps, diagnostics.steps)
        reference, measured = diagnostics['reference'], diagnostics['measured']
        diagnostic_rows = np.column_stack([
            diagnostics.steps.astype(np.float64), command['source'][at],
            diagnostics['health'], reference, measured, reference - measured,
            command['u'][at], diagnostics['terms'], diagnostics['parameters'],
            diagnostics['covariance_diagonal'], diagnostics['covariance_trace'],
            diagnostics['prediction_error']])
    return {
        'truth': rows(s.truth, ('theta', 'omega', 'u_applied', 'stack_voltage',
                                'hysteresis_state', 'antenna_loaded', 'disturbance')),
        'measurement': rows(s.measurement, ('measured', 'sensor_displacement')),
        'command': rows(command, ('u', 'saturated', 'source')),
        'diagnostics': diagnostic_rows,
    }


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


def recorded_window(window_s: Tuple[float, float], data: RunData) -> Tuple[float, float]:
    """``window_s`` [s] cut to the recorded run (a 2 s run summarised with the default
    [1, 4] s window reports [1, 2] s, as it computes), or, if nothing of it was recorded,
    the default window of the recorded length, [min(1, T/4), T].

    The recorded length T is the run's nominal one, steps × Ts (a 4 s run's steps are
    0 … 39999: it ends at 4 s, not at its last sample's 3.9999 s); the window is inclusive,
    so it holds the same samples either way.
    """
    end_s = (float(data.steps[-1]) + 1) * data.sample_period_s if len(data.steps) else 0.0
    start, end = float(window_s[0]), min(float(window_s[1]), end_s)
    if start >= end:
        start, end = min(1.0, end_s / 4), end_s
    return start, end


def summarize(data: RunData, window_s: Tuple[float, float],
              metrics: Optional[Dict[str, dict]] = None) -> RunSummary:
    """Compute ``metrics`` (default: tracking only) from ``data``."""
    metrics = metrics or {'tracking': {}}
    ts = data.sample_period_s
    window_s = recorded_window(window_s, data)
    errors = tracking_error_stats(data.steps, data.truth_rad, data.reference_rad, ts, window_s)
    summary = RunSummary(data.bag, data.truth_steps, ts, tuple(window_s), errors,
                         data.topic_counts, metrics=metrics, wall_time_s=data.wall_time_s,
                         real_time_factor=data.real_time_factor,
                         processes={name: dict(usage) for name, usage in data.processes.items()},
                         parameter_changes=list(data.parameter_changes),
                         foreign=dict(data.foreign), rejected=dict(data.rejected),
                         deadline=data.deadline, paced_wall_s=data.paced_wall_s,
                         paced_start_delay_s=data.paced_start_delay_s)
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
    return summary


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
