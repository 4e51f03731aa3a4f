"""A recording as step-aligned arrays, and its per-step signals as rows (ROS-free).

:func:`load_run` decodes a recording into the arrays of :class:`RunData` (truth,
measurement, reference and command over the steps that have all four, with the run's
statuses, events and estimates), all in memory; :func:`load_signals` (:func:`signal_rows`
block by block) gives every number of the per-step signals as rows, the same whatever the
message layout. :mod:`pos_analysis.summary` computes a run's summary from them.
"""

from dataclasses import dataclass, field
from typing import Dict, Iterable, Iterator, List, Optional, Tuple

import numpy as np

from pos_analysis.deadline import (PACED_RUN_EVENT, DeadlineStats,
                                   deadline_columns, deadline_stats, paced_run_times)
from pos_analysis.signals import Block, RecordingSignals, StepJoin, signal_blocks
from pos_common.live_changes import PARAMETER_CHANGE
from pos_common.topic_names import EVENTS, suite_topic
from pos_recording.bag import BagReader

__all__ = ['ALIGNED', 'RunData', 'aligned_blocks', 'run_header', 'load_run', 'paced_times',
           'recorded_parameter_changes', 'SIGNAL_ROWS', 'signal_rows', 'load_signals']

ALIGNED = {'truth': {'theta': 'truth_rad'}, 'measurement': {'measured': 'measured_rad'},
           'reference': {'reference': 'reference_rad'}, 'command': {'u': 'u_v'}}
"""The signals of :class:`RunData`: table -> {column: name}, aligned on the steps that have
all four."""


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


def aligned_blocks(path, signals: RecordingSignals, progress=None,
                    block_rows: Optional[int] = None) -> Iterator[Block]:
    """The recording's blocks (:func:`~pos_analysis.signals.signal_blocks`), and after each
    the rows of :data:`ALIGNED` it completed (table ``joined``); ``signals.truth_rows``
    counts the truth rows read."""
    join = StepJoin(ALIGNED)
    for block in signal_blocks(path, signals, progress, block_rows=block_rows):
        yield block
        joined = join.add(block)
        if joined is not None:
            yield joined
    joined = join.finish()
    if joined is not None:
        yield joined
    signals.truth_rows = join.rows['truth']


def run_header(path, signals: RecordingSignals, **arrays) -> 'RunData':
    """A :class:`RunData` of ``signals``' statuses and events, with ``arrays``."""
    result = signals.result
    return RunData(
        str(BagReader(path).path), sample_period_s=float(signals.sample_period_s),
        topic_counts=signals.topic_counts, truth_steps=int(signals.truth_rows),
        wall_time_s=result.wall_time_s if result else None,
        real_time_factor=result.real_time_factor if result else None,
        estimate_layout=signals.parameter_layout,
        processes={suite_topic(reporter, signals.namespace).lstrip('/'): {
            'cpu_time_s': float(m.cpu_time_s), 'peak_rss_bytes': int(m.peak_rss_bytes),
            'wall_time_s': float(m.wall_time_s), 'steps': int(m.step)}
            for reporter, m in sorted(signals.finished.items())},
        parameter_changes=recorded_parameter_changes(path, signals.run_token or None),
        foreign=dict(signals.foreign), rejected=dict(signals.rejected),
        **dict(zip(('paced_wall_s', 'paced_start_delay_s'),
                   paced_times(path, signals.run_token or None) or (None, None),
                   strict=True)),
        **arrays)


def load_run(path, progress=None) -> RunData:
    """Truth, measurement, reference and command of the recording at ``path``, aligned on
    the steps that have all four, all in memory (for short recordings and tests;
    :func:`analyse_recording` reads a long one in blocks).

    ``progress(done, total)``, if given, is called while the recording is read.

    Raises
    ------
    BagError
        The recording is missing, truncated before any data, or corrupted.
    """
    signals = RecordingSignals()
    parts: Dict[str, List[np.ndarray]] = {name: [] for name in
                                          ('steps', *[n for c in ALIGNED.values()
                                                      for n in c.values()])}
    diagnostics: List[Block] = []
    lateness, missed, io_latency = [], [], []
    for block in aligned_blocks(path, signals, progress):
        if block.table == 'joined':
            parts['steps'].append(block.steps)
            for name, values in block.columns.items():
                parts[name].append(values)
        elif block.table == 'diagnostics':
            diagnostics.append(block)
        elif block.table == 'deadline':
            block_lateness, block_missed, block_io = deadline_columns(block)
            lateness.append(block_lateness)
            missed.append(block_missed)
            io_latency.append(block_io)
    arrays = {name: (np.concatenate(values) if values else
                     (np.zeros(0, dtype=np.int64) if name == 'steps' else np.zeros((0, 2))))
              for name, values in parts.items()}
    estimated = bool(diagnostics) and diagnostics[0]['parameters'].shape[1] > 0
    if estimated:
        arrays.update(estimate_steps=np.concatenate([b.steps for b in diagnostics]),
                      estimates=np.concatenate([b['parameters'] for b in diagnostics]),
                      covariance_trace=np.concatenate([b['covariance_trace'][:, 0]
                                                       for b in diagnostics]))
    if lateness:
        arrays['deadline'] = deadline_stats(
            np.concatenate(lateness), np.concatenate(missed),
            None if any(io is None for io in io_latency) else np.concatenate(io_latency))
    return run_header(path, signals, **arrays)


def paced_times(path, run_token: Optional[int]) -> Optional[Tuple[float, float]]:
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


SIGNAL_ROWS = {
    'truth': ('theta', 'omega', 'u_applied', 'stack_voltage', 'hysteresis_state',
              'antenna_loaded', 'disturbance'),
    'measurement': ('measured', 'sensor_displacement'),
    'command': ('u', 'saturated', 'source'),
    'diagnostics': ('source', 'health', 'reference', 'measured', 'reference - measured', 'u',
                    'terms', 'parameters', 'covariance_diagonal', 'covariance_trace',
                    'prediction_error'),
}
"""The rows of :func:`load_signals`: table -> its columns after the step, in order."""


def signal_rows(path, topics: Optional[Iterable[str]] = None,
                block_rows: Optional[int] = None) -> Iterator[Tuple[str, np.ndarray]]:
    """(name, rows) of the per-step signals of a recording, each table's rows in step order
    (float64 (n, 1 + fields), as :func:`load_signals` describes them), in blocks of about
    ``block_rows`` rows (None: each table whole, at the end)."""
    for block in signal_blocks(path, topics=topics, block_rows=block_rows):
        names = SIGNAL_ROWS.get(block.table)
        if names is None:
            continue
        columns = []
        for name in names:
            if name == 'reference - measured':
                columns.append(block['reference'] - block['measured'])
            else:
                columns.append(block[name])
        yield block.table, np.column_stack([block.steps.astype(np.float64), *columns])


def load_signals(path, topics: Optional[Iterable[str]] = None) -> Dict[str, np.ndarray]:
    """Every number of the per-step signals of a recording, step by step (float64).

    ``truth``, ``measurement``, ``command`` and ``diagnostics``: one row per step in step
    order — the step, then the fields of the per-step message (PlantTruth, TiltMeasurement
    with the raw sensor readings, DriveCommand, ControllerDiagnostics) in definition order,
    booleans as 0/1, arrays flattened in place (the diagnostics' row: the step, the
    command's source, health, reference, measured, reference − measured, the command u,
    terms, parameters, covariance diagonal and trace, prediction error). The same whether
    the recording holds sample blocks or per-step messages, so two recordings with equal
    arrays hold the same numbers bit for bit, whatever the message layout
    (``tools/fingerprint.py``). ``topics`` limits the reading to those topics. All in
    memory; :func:`signal_rows` gives the same rows block by block.
    """
    rows = {name: np.zeros((0, 1)) for name in SIGNAL_ROWS}
    rows.update(signal_rows(path, topics))
    return rows
