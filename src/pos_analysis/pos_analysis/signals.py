"""The per-step signals of a recording, however it was recorded (ROS-free).

A run's recording holds the plant's and the controller's samples in blocks of steps
(``/pos/plant/samples``, ``/pos/controller/samples``); a recording made before that, or of a
replay that expanded the blocks, holds per-step messages (``/pos/truth``,
``/pos/measurement``, ``/pos/command``, ``/pos/controller/diagnostics``). :func:`read_signals`
reads either into the same step-ordered arrays, so every analysis works on both.
"""

from dataclasses import dataclass, field
from typing import Callable, Dict, Iterable, List, Optional

import numpy as np

from pos_common.message_constants import STATE_FINISHED
from pos_common.topic_names import (COMMAND, CONTROLLER_SAMPLES, DIAGNOSTICS, MEASUREMENT,
                                    PLANT_SAMPLES, REFERENCE, STATUS, TRUTH)
from pos_recording.bag import BagReader

__all__ = ['Table', 'RecordingSignals', 'read_signals', 'foreign_messages']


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
        signals.deadline.add_block(steps, lateness_ns=np.asarray(lateness, dtype=np.int64),
                                   missed=np.asarray(m.missed, dtype=bool))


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


def foreign_messages(other_token: Dict[str, int], without_token: Dict[str, int],
                     finished: Dict[str, object], complete: bool) -> Dict[str, int]:
    """Messages per topic from outside the run: the one account of them, which the
    orchestrator prints and ``summarize`` prints from the same recording.

    Parameters
    ----------
    other_token : dict
        Messages per topic that carry another run token than the run's.
    without_token : dict
        Messages per topic of types that carry none (``/clock``): anyone's.
    finished : dict
        The last FINISHED status of each of the run's reporters (its per-topic published
        counts).
    complete : bool
        Whether the run completed (the orchestrator recorded its result): only then are
        the counts of what its nodes published final.

    A message with the run's token is the run's, also one its node sent after its FINISHED
    status. On a topic without a token, the messages beyond what the run's nodes published
    are another's; before the run completed that cannot be told, and none is counted.
    """
    foreign = {topic: count for topic, count in other_token.items() if count}
    if not complete:
        return foreign
    published: Dict[str, int] = {}
    for status in finished.values():
        for topic, count in zip(status.topics, status.message_counts, strict=True):
            published[topic] = published.get(topic, 0) + int(count)
    for topic, count in without_token.items():
        beyond = count - published.get(topic, 0)
        if beyond > 0:
            foreign[topic] = foreign.get(topic, 0) + beyond
    return dict(sorted(foreign.items()))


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
