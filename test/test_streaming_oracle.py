"""The oracle of test_streaming: the reading and the summary's numbers as they were at
fb7a9c5, before the recordings were read in blocks — the whole recording in memory, decoded
by mcap-ros2-support (lists, not numpy arrays), the tracking error's RMS by numpy's
pairwise ``np.mean``, the lateness percentiles by ``np.percentile``. Kept verbatim in
substance (names prefixed), so that the streaming analysis is checked against the code it
replaced, not against itself. No tests here."""

from dataclasses import dataclass, field
from typing import Callable, Dict, Iterable, List, Optional

import numpy as np

from pos_analysis.signals import foreign_messages
from pos_analysis.summary import RunData, recorded_parameter_changes, _paced_times
from pos_common.message_constants import STATE_FINISHED
from pos_common.topic_names import (COMMAND, CONTROLLER_SAMPLES, DIAGNOSTICS, MEASUREMENT,
                                    PLANT_SAMPLES, REFERENCE, STATUS, TRUTH, suite_topic)
from pos_recording.bag import BagReader
from pos_stage_model.units import URAD

class Table:
    """Columns of per-step values, filled block by block or row by row, read in step order.

    Each column is (N, width) float64; :meth:`finish` sorts the rows by step (a recording is
    in receive order) and keeps the last of any repeated step.
    """

    def __init__(self):
        self._steps: List[np.ndarray] = []
        self._columns: Dict[str, List[np.ndarray]] = {}
        self.steps = np.zeros(0, dtype=np.int64)
        self.columns: Dict[str, np.ndarray] = {}

    def add_block(self, steps, **columns) -> None:
        """Rows for ``steps`` (n,); each column (n,) or (n × width,) flattened."""
        steps = np.asarray(steps, dtype=np.int64)
        self._steps.append(steps)
        for name, values in columns.items():
            values = np.asarray(values, dtype=np.float64)
            self._columns.setdefault(name, []).append(values.reshape(len(steps), -1))

    def add_row(self, step: int, **columns) -> None:
        self.add_block([step], **{name: np.atleast_1d(np.asarray(values, dtype=np.float64))
                                  for name, values in columns.items()})

    def finish(self) -> 'Table':
        if not self._steps:
            return self
        steps = np.concatenate(self._steps)
        order = np.argsort(steps, kind='stable')
        keep = np.ones(len(order), dtype=bool)
        keep[:-1] = steps[order][1:] != steps[order][:-1]   # the last of a repeated step
        index = order[keep]
        self.steps = steps[index]
        self.columns = {name: np.concatenate(parts)[index]
                        for name, parts in self._columns.items()}
        return self

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def __len__(self) -> int:
        return len(self.steps)


@dataclass
class RecordingSignals:
    """Everything per step a recording holds (SI).

    ``truth``: theta, omega, u_applied, stack_voltage (4), hysteresis_state, antenna_loaded,
    disturbance. ``measurement``: measured, sensor_displacement (4). ``command``: u,
    saturated, source. ``diagnostics``: health, reference, measured, terms, parameters,
    covariance_diagonal, covariance_trace, prediction_error. ``reference``: reference (r(k)
    of each step published). Columns of two values are (x, y).
    """

    truth: Table = field(default_factory=Table)
    measurement: Table = field(default_factory=Table)
    command: Table = field(default_factory=Table)
    diagnostics: Table = field(default_factory=Table)
    reference: Table = field(default_factory=Table)
    sample_period_s: float = 0.0
    topic_counts: Dict[str, int] = field(default_factory=dict)
    hysteresis_layout: str = ''
    term_layout: str = ''
    parameter_layout: str = ''
    result: Optional[object] = None
    """The orchestrator's FINISHED status (wall time, real-time factor), if recorded."""
    finished: Dict[str, object] = field(default_factory=dict)
    """The last FINISHED status of each reporter (its CPU time, peak memory, wall time)."""
    run_token: int = 0
    """The run's token, stored with the experiment (0: not stored, every message read)."""
    foreign: Dict[str, int] = field(default_factory=dict)
    """Messages per topic from outside the run (a stranger, a replay, another experiment):
    recorded, not read (:func:`foreign_messages`, the one account of them)."""
    namespace: str = ''
    """The namespace the run had, stored with the experiment ('' for none)."""
    rejected: Dict[str, Dict[str, int]] = field(default_factory=dict)
    """Inputs each node refused, by kind (``plant``, ``controller``: the counts of its last
    sample block)."""
    deadline: Table = field(default_factory=Table)
    """A real-time run's per-step deadlines (PlantSamples' ``lateness_ns``, ``missed`` as
    0/1); empty for lockstep runs and for recordings made before the fields existed."""


def _rejected(signals: RecordingSignals, node: str, m) -> None:
    kinds = getattr(m, 'rejected_kinds', None)       # absent in bags of older versions
    if kinds:
        signals.rejected[node] = dict(zip(kinds, (int(c) for c in m.rejected_counts),
                                          strict=True))


def _numbers(values) -> np.ndarray:
    """A decoded array field as float64: ``uint8[]`` fields decode to bytes."""
    if isinstance(values, (bytes, bytearray)):
        return np.frombuffer(values, dtype=np.uint8).astype(np.float64)
    return np.asarray(values, dtype=np.float64)


def _xy(x, y) -> np.ndarray:
    return np.column_stack([np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)])


def _plant_samples(signals: RecordingSignals, m) -> None:
    steps = m.start_step + np.arange(len(m.theta_x_rad))
    _rejected(signals, 'plant', m)
    signals.sample_period_s = signals.sample_period_s or m.step_period_s
    signals.hysteresis_layout = m.hysteresis_layout
    signals.truth.add_block(
        steps, theta=_xy(m.theta_x_rad, m.theta_y_rad),
        omega=_xy(m.omega_x_rad_s, m.omega_y_rad_s),
        u_applied=_xy(m.u_applied_x_v, m.u_applied_y_v), stack_voltage=m.stack_voltage_v,
        hysteresis_state=(np.asarray(m.hysteresis_state, dtype=np.float64)
                          if m.hysteresis_size else np.zeros((len(steps), 0))),
        antenna_loaded=np.asarray(m.antenna_loaded, dtype=np.float64),
        disturbance=_xy(m.disturbance_x_rad, m.disturbance_y_rad))
    signals.measurement.add_block(steps, measured=_xy(m.measured_x_rad, m.measured_y_rad),
                                  sensor_displacement=m.sensor_displacement_m)
    lateness = getattr(m, 'lateness_ns', None)       # absent in bags of older versions
    if lateness is not None and len(lateness):
        io_latency = getattr(m, 'io_latency_ns', None)
        io = ({} if io_latency is None or len(io_latency) != len(lateness) else
              {'io_latency_ns': np.asarray(io_latency, dtype=np.int64)})
        signals.deadline.add_block(steps, lateness_ns=np.asarray(lateness, dtype=np.int64),
                                   missed=np.asarray(m.missed, dtype=bool), **io)


def _controller_samples(signals: RecordingSignals, m) -> None:
    steps = m.start_step + np.arange(len(m.u_x_v))
    _rejected(signals, 'controller', m)
    signals.command.add_block(steps, u=_xy(m.u_x_v, m.u_y_v),
                              saturated=_xy(m.saturated_x, m.saturated_y),
                              source=_numbers(m.source))
    diagnostic_steps = np.asarray(m.diagnostics_step, dtype=np.int64)
    if not len(diagnostic_steps):
        return
    count = len(diagnostic_steps)
    signals.term_layout = m.term_layout
    signals.parameter_layout = m.parameter_layout
    signals.diagnostics.add_block(
        diagnostic_steps, health=_numbers(m.health),
        reference=_xy(m.reference_x_rad, m.reference_y_rad),
        measured=_xy(m.measured_x_rad, m.measured_y_rad),
        terms=np.asarray(m.terms, dtype=np.float64).reshape(count, -1),
        parameters=np.asarray(m.parameters, dtype=np.float64).reshape(count, -1),
        covariance_diagonal=np.asarray(m.covariance_diagonal,
                                       dtype=np.float64).reshape(count, -1),
        covariance_trace=(np.asarray(m.covariance_trace, dtype=np.float64)
                          if len(m.covariance_trace) else np.zeros(count)),
        prediction_error=(_xy(m.prediction_error_x_rad, m.prediction_error_y_rad)
                          if len(m.prediction_error_x_rad) else np.zeros((count, 2))))


def _truth(signals: RecordingSignals, m) -> None:
    signals.hysteresis_layout = m.hysteresis_layout
    signals.truth.add_row(
        m.step, theta=(m.theta_x_rad, m.theta_y_rad), omega=(m.omega_x_rad_s, m.omega_y_rad_s),
        u_applied=(m.u_applied_x_v, m.u_applied_y_v), stack_voltage=m.stack_voltage_v,
        hysteresis_state=np.asarray(m.hysteresis_state, dtype=np.float64),
        antenna_loaded=float(m.antenna_loaded),
        disturbance=(m.disturbance_x_rad, m.disturbance_y_rad))


def _measurement(signals: RecordingSignals, m) -> None:
    # A TiltMeasurement recorded before the raw readings moved to PlantSamples has them.
    readings = getattr(m, 'sensor_displacement_m', None)
    signals.measurement.add_row(m.step, measured=(m.theta_x_rad, m.theta_y_rad),
                                sensor_displacement=readings if readings is not None
                                else np.full(4, np.nan))


def _command(signals: RecordingSignals, m) -> None:
    signals.command.add_row(m.step, u=(m.u_x_v, m.u_y_v),
                            saturated=(float(m.saturated_x), float(m.saturated_y)),
                            source=float(m.source))


def _diagnostics(signals: RecordingSignals, m) -> None:
    signals.term_layout = m.term_layout
    signals.parameter_layout = m.parameter_layout
    signals.diagnostics.add_row(
        m.step, health=float(m.health), reference=(m.reference_x_rad, m.reference_y_rad),
        measured=(m.measured_x_rad, m.measured_y_rad),
        terms=np.asarray(m.terms, dtype=np.float64),
        parameters=np.asarray(m.parameters, dtype=np.float64),
        covariance_diagonal=np.asarray(m.covariance_diagonal, dtype=np.float64),
        covariance_trace=m.covariance_trace,
        prediction_error=(m.prediction_error_x_rad, m.prediction_error_y_rad))


def _reference(signals: RecordingSignals, m) -> None:
    signals.sample_period_s = m.step_period_s
    signals.reference.add_block(m.start_step + np.arange(len(m.theta_x_rad)),
                                reference=_xy(m.theta_x_rad, m.theta_y_rad))


def _status(signals: RecordingSignals, m) -> None:
    if m.state != STATE_FINISHED:
        return
    signals.finished[m.reporter] = m
    if m.reporter == '/orchestrator':
        signals.result = m


_READERS = {PLANT_SAMPLES: _plant_samples, CONTROLLER_SAMPLES: _controller_samples,
            TRUTH: _truth, MEASUREMENT: _measurement, COMMAND: _command,
            DIAGNOSTICS: _diagnostics, REFERENCE: _reference, STATUS: _status}


def read_signals(path, progress: Optional[Callable[[int, Optional[int]], None]] = None,
                 topics: Optional[Iterable[str]] = None) -> RecordingSignals:
    """Every per-step signal of the recording at ``path`` (see module docstring).

    ``progress(done, total)``, if given, is called every 1 000 messages and at the end;
    ``topics``, if given, limits the reading to those topics. With the run token stored
    with the experiment, messages carrying another token are counted in ``foreign`` and not
    read, so a stranger's message cannot corrupt the run's signals.

    Raises
    ------
    BagError
        The recording is missing, truncated before any data, or corrupted.
    """
    reader = BagReader(path)
    signals = RecordingSignals()
    total = reader.message_count()
    stored = reader.experiment_record.get('run_token', '')
    run_token = signals.run_token = int(stored) if stored.isdigit() else 0
    signals.namespace = reader.namespace
    done = 0
    other_token: Dict[str, int] = {}
    without_token: Dict[str, int] = {}
    for item in reader.messages(None if topics is None else list(topics)):
        done += 1
        if progress is not None and done % 1000 == 0:
            progress(done, total)
        signals.topic_counts[item.topic] = signals.topic_counts.get(item.topic, 0) + 1
        token = getattr(item.message, 'run_token', None)
        if token is None:
            without_token[item.topic] = without_token.get(item.topic, 0) + 1
        elif run_token and token != run_token:
            other_token[item.topic] = other_token.get(item.topic, 0) + 1
            continue
        read = _READERS.get(item.topic)
        if read is not None:
            read(signals, item.message)
    if progress is not None:
        progress(done, total)
    signals.foreign = foreign_messages(other_token, without_token, signals.finished,
                                       complete=signals.result is not None)
    for table in (signals.truth, signals.measurement, signals.command, signals.diagnostics,
                  signals.reference, signals.deadline):
        table.finish()
    return signals


def old_load_run(path) -> RunData:
    """fb7a9c5's ``load_run``."""
    signals = read_signals(path)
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
    deadline = None
    if len(signals.deadline):
        io = signals.deadline.columns.get('io_latency_ns')
        deadline = old_deadline_stats(signals.deadline['lateness_ns'][:, 0].astype(np.int64),
                                      signals.deadline['missed'][:, 0] != 0,
                                      None if io is None else io[:, 0].astype(np.int64))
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
                   deadline, *(_paced_times(path, signals.run_token or None)
                               or (None, None)))


def old_load_signals(path, topics=None) -> Dict[str, np.ndarray]:
    """fb7a9c5's ``load_signals``."""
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


def old_tracking_error_stats(steps, truth_rad, reference_rad, sample_period_s, window_s):
    """fb7a9c5's ``tracking_error_stats``: {axis: (max |e| [µrad], rms [µrad], samples)}."""
    time_s = np.asarray(steps) * sample_period_s
    inside = (time_s >= window_s[0] - 1e-12) & (time_s <= window_s[1] + 1e-12)
    error = (np.asarray(truth_rad) - np.asarray(reference_rad))[inside]
    result = {}
    for index, axis in enumerate('xy'):
        e = error[:, index]
        if e.size == 0:
            result[axis] = (float('nan'), float('nan'), 0)
        else:
            result[axis] = (float(np.max(np.abs(e)) / URAD),
                            float(np.sqrt(np.mean(e**2)) / URAD), int(e.size))
    return result


def old_deadline_stats(lateness, missed, io_latency=None):
    """fb7a9c5's ``deadline_stats`` (np.percentile), as a DeadlineStats; with the I/O
    latency's p50 / p99.9 / max by np.percentile too."""
    from pos_analysis.deadline import DeadlineStats, longest_run
    lateness = np.asarray(lateness, dtype=np.int64)
    missed = np.asarray(missed, dtype=bool)
    if len(lateness) == 0:
        return DeadlineStats(0, 0.0, 0.0, 0.0, 0.0, 0, 0)
    p50, p99, p999 = np.percentile(lateness, [50.0, 99.0, 99.9]) / 1e3
    io = {}
    if io_latency is not None:
        io_p50, io_p999 = np.percentile(io_latency, [50.0, 99.9]) / 1e3
        io = dict(p50_io_us=float(io_p50), p999_io_us=float(io_p999),
                  max_io_us=float(np.max(io_latency)) / 1e3)
    return DeadlineStats(len(lateness), float(p50), float(p99), float(p999),
                         float(lateness.max()) / 1e3, int(missed.sum()), longest_run(missed),
                         **io)
