"""The live view's channels, defined once: names, schemas and the message builder (ROS-free).

The live bridge (:mod:`pos_live.live_bridge_node`) and the export
(:mod:`pos_live.export`) both turn the suite's sample blocks into these channels with
:class:`LiveFrames`, and both write them through :class:`SdkChannels` (foxglove-sdk
channels in one :class:`foxglove.Context`: a WebSocket server's, or an MCAP file's), so a
live view and an exported recording carry the same channels, schemas and values.

Every per-sample message carries its step index (``step``) and is stamped (the Foxglove log
time) with the run's time ``step × Ts`` (simulated time in a lockstep run; the paced time
since t0 in a real-time run). Values are SI as the suite records them: tilt [rad], drive
[V], lateness [ns]. Per-step channels keep the steps that are multiples of
``every_steps`` (the decimation; the bag stays complete); MVSTC's estimates come from the
controller's diagnostics rows at those steps (so ``every_steps`` should be a multiple of
the controller's ``diagnostics_every_steps``). Events are Foxglove ``Log`` messages.
"""

from dataclasses import dataclass
from typing import Dict, Iterator, List, Optional, Tuple

import numpy as np

from pos_analysis import signals as recording_signals
from pos_common.message_constants import SEVERITY_ERROR, SEVERITY_WARNING
from pos_common.sim_time import step_time_ns
from pos_common.topic_names import CONTROLLER_SAMPLES, PLANT_SAMPLES, REFERENCE

__all__ = ['ChannelSpec', 'CHANNELS', 'EVENTS_CHANNEL', 'Frame', 'LiveFrames', 'SdkChannels',
           'log_fields', 'channel_fields', 'TOPIC_PREFIX', 'block_signals', 'BLOCK_TOPICS']

TOPIC_PREFIX = '/live'
"""Every channel of the live view is under this prefix (apart from the suite's own topics,
which carry sample blocks Foxglove cannot plot)."""


def _number(description: str) -> dict:
    return {'type': 'number', 'description': description}


def _integer(description: str) -> dict:
    return {'type': 'integer', 'description': description}


def _xy(description: str) -> dict:
    return {'type': 'object', 'description': description,
            'properties': {'x': _number(f'{description}, about +x'),
                           'y': _number(f'{description}, about +y')},
            'required': ['x', 'y']}


_STEP = _integer('Loop step k of the sample (time k Ts)')


@dataclass(frozen=True)
class ChannelSpec:
    """A JSON channel of the live view.

    Attributes
    ----------
    topic : str
        Foxglove topic.
    title : str
        Schema name (``pos_live.<Kind>``).
    description : str
        What a message holds.
    properties : dict
        JSON schema of each field (``step`` first).
    optional : tuple of str
        Fields a message may lack (recordings made before they existed).
    """

    topic: str
    title: str
    description: str
    properties: Dict[str, dict]
    optional: Tuple[str, ...] = ()

    @property
    def schema(self) -> dict:
        """The channel's JSON schema (draft 2020-12, object)."""
        return {'$schema': 'https://json-schema.org/draft/2020-12/schema',
                'title': self.title, 'description': self.description, 'type': 'object',
                'properties': self.properties,
                'required': [name for name in self.properties if name not in self.optional]}


CHANNELS: Dict[str, ChannelSpec] = {spec.topic: spec for spec in (
    ChannelSpec(f'{TOPIC_PREFIX}/reference', 'pos_live.Reference',
                'The trajectory r(k) of the step [rad] (/pos/reference)',
                {'step': _STEP, 'reference': _xy('Reference tilt r(k) [rad]')}),
    ChannelSpec(f'{TOPIC_PREFIX}/tilt', 'pos_live.Tilt',
                "The stage's true tilt and the sensors' measurement of the step [rad] "
                '(/pos/plant/samples)',
                {'step': _STEP, 'true': _xy('True tilt theta(k) [rad]'),
                 'measured': _xy('Measured tilt y(k) [rad]')}),
    ChannelSpec(f'{TOPIC_PREFIX}/error', 'pos_live.TrackingError',
                'Tracking error: true tilt - reference at the same step [rad] (the '
                "suite's reported error)",
                {'step': _STEP, 'error': _xy('theta(k) - r(k) [rad]')}),
    ChannelSpec(f'{TOPIC_PREFIX}/drive', 'pos_live.Drive',
                "The controller's drive of the step [V] and its saturation flags "
                '(/pos/controller/samples)',
                {'step': _STEP, 'drive': _xy('Drive u(k) [V]'),
                 'saturated_x': {'type': 'boolean', 'description': 'u_x was saturated'},
                 'saturated_y': {'type': 'boolean', 'description': 'u_y was saturated'},
                 'source': _integer('DriveCommand.SOURCE_* of the command')}),
    ChannelSpec(f'{TOPIC_PREFIX}/mvstc', 'pos_live.Estimates',
                "The control law's loop state at a diagnostics step: the estimator's health, "
                'its parameter estimates (named by parameter_names), the covariance trace '
                'and the one-step prediction error per axis',
                {'step': _STEP,
                 'health': _integer('ControllerDiagnostics.HEALTH_* of the estimator'),
                 'parameters': {'type': 'array', 'items': {'type': 'number'},
                                'description': 'Parameter estimates (parameter_names)'},
                 'parameter_names': {'type': 'array', 'items': {'type': 'string'},
                                     'description': 'The name of each estimate'},
                 'covariance_trace': _number("Trace of the estimator's covariance"),
                 'prediction_error': _xy('One-step prediction error [rad]')}),
    ChannelSpec(f'{TOPIC_PREFIX}/deadline', 'pos_live.Deadline',
                "A real-time run's deadline of the step (lockstep runs have none)",
                {'step': _STEP,
                 'lateness_ns': _integer('How long after its deadline t0 + k Ts the I/O '
                                         'of the step began [ns]'),
                 'missed': {'type': 'boolean',
                            'description': 'Its drive was written after its period ended'},
                 'io_latency_ns': _integer('From the I/O of the step begun to its drive '
                                           'written [ns] (absent in older recordings)')},
                ('io_latency_ns',)),
)}
"""The JSON channels of the live view, by topic."""

EVENTS_CHANNEL = f'{TOPIC_PREFIX}/events'
"""The run's events (/pos/events) as Foxglove ``Log`` messages: level from the severity, name
the node that raised it, message ``[step k] code: text``."""

LOG_FIELDS = ('timestamp', 'level', 'message', 'name', 'file', 'line')
"""The fields of ``foxglove.Log`` (the message paths a layout may use on the events)."""


def channel_fields(topic: str) -> List[str]:
    """Every message path below ``topic``'s root that its schema defines (``a``, ``a.x``)."""
    if topic == EVENTS_CHANNEL:
        return list(LOG_FIELDS) + ['timestamp.sec', 'timestamp.nsec']
    paths = []

    def walk(prefix: str, properties: dict) -> None:
        for name, schema in properties.items():
            paths.append(prefix + name)
            if schema.get('type') == 'object':
                walk(prefix + name + '.', schema['properties'])
    walk('', CHANNELS[topic].properties)
    return paths


@dataclass(frozen=True)
class Frame:
    """One message of the live view: ``payload`` (a JSON object, or the fields of a
    ``foxglove.Log`` for :data:`EVENTS_CHANNEL`) on ``topic`` at ``log_time_ns``."""

    topic: str
    log_time_ns: int
    payload: dict


def _pairs(values: np.ndarray) -> List[dict]:
    return [{'x': x, 'y': y} for x, y in values.tolist()]


_LEVELS = {SEVERITY_WARNING: 3, SEVERITY_ERROR: 4}
"""Event severity → foxglove.Log level (INFO 2, WARNING 3, ERROR 4)."""


def log_fields(event) -> Dict[str, object]:
    """The ``foxglove.Log`` fields of an Event message (decoded from a bag or taken from the
    graph): ``timestamp`` (sec, nsec) from its stamp, ``level``, ``name``, ``message``."""
    stamp = event.header.stamp
    return {'timestamp': (int(stamp.sec), int(stamp.nanosec)),
            'level': _LEVELS.get(int(event.severity), 2), 'name': event.source,
            'message': f'[step {int(event.step)}] {event.code}: {event.text}'}


BLOCK_TOPICS = (REFERENCE, PLANT_SAMPLES, CONTROLLER_SAMPLES)
"""The suite's topics the per-sample channels are built from."""


def block_signals(topic: str, message) -> 'recording_signals.RecordingSignals':
    """The per-step signals of one message of ``topic`` (:data:`BLOCK_TOPICS`), decoded
    by the recording's own readers (:mod:`pos_analysis.signals`), so a block seen live
    reads as the same block read from the bag."""
    return recording_signals.message_signals(topic, message)


class LiveFrames:
    """Builds the live view's frames from the per-step signals of sample blocks.

    Parameters
    ----------
    every_steps : int >= 1
        Keep the steps that are multiples of this (the decimation).

    :meth:`frames` takes a :class:`pos_analysis.signals.RecordingSignals` (of one block, as
    the bridge decodes it, or of a whole recording, as the export reads it); the reference
    of each kept step is remembered until the truth of that step arrives, so the tracking
    error joins the trajectory's chunks (published ahead) with the plant's blocks.
    """

    MAX_PENDING_REFERENCES = 1_000_000
    """Kept reference steps waiting for their truth (a run whose plant never answers cannot
    grow memory without bound)."""

    def __init__(self, every_steps: int):
        if int(every_steps) < 1:
            raise ValueError(f'every_steps = {every_steps!r}: must be >= 1')
        self.every_steps = int(every_steps)
        self._references: Dict[int, Tuple[float, float]] = {}
        self.sample_period_s = 0.0

    def _kept(self, steps: np.ndarray) -> np.ndarray:
        return np.flatnonzero(steps % self.every_steps == 0)

    def time_ns(self, step: int) -> int:
        """The log time of step ``step``: step × Ts [ns]."""
        return step_time_ns(step, self.sample_period_s)

    def frames(self, signals, sample_period_s: Optional[float] = None) -> Iterator[Frame]:
        """The frames of ``signals`` (reference, tilt and error, drive, estimates, deadline),
        in that order; ``sample_period_s`` [s] (Ts) if ``signals`` does not carry it."""
        self.sample_period_s = (sample_period_s or signals.sample_period_s
                                or self.sample_period_s)
        yield from self._reference(signals.reference)
        yield from self._tilt(signals.truth, signals.measurement)
        yield from self._drive(signals.command)
        yield from self._estimates(signals.diagnostics, signals.parameter_layout)
        yield from self._deadline(signals.deadline)

    def _reference(self, table) -> Iterator[Frame]:
        if not len(table):
            return
        index = self._kept(table.steps)
        steps = table.steps[index].tolist()
        values = table['reference'][index]
        topic = f'{TOPIC_PREFIX}/reference'
        if len(self._references) < self.MAX_PENDING_REFERENCES:
            self._references.update(zip(steps, map(tuple, values.tolist()), strict=True))
        for step, value in zip(steps, _pairs(values), strict=True):
            yield Frame(topic, self.time_ns(step), {'step': step, 'reference': value})

    def _tilt(self, truth, measurement) -> Iterator[Frame]:
        if not len(truth):
            return
        index = self._kept(truth.steps)
        steps = truth.steps[index].tolist()
        true = truth['theta'][index]
        measured = dict(zip(measurement.steps.tolist(), measurement['measured'].tolist(),
                            strict=True)) if len(measurement) else {}
        topic, error_topic = f'{TOPIC_PREFIX}/tilt', f'{TOPIC_PREFIX}/error'
        for step, (tx, ty) in zip(steps, true.tolist(), strict=True):
            time_ns = self.time_ns(step)
            mx, my = measured.get(step, (None, None))
            yield Frame(topic, time_ns, {'step': step, 'true': {'x': tx, 'y': ty},
                                         'measured': {'x': mx, 'y': my}})
            reference = self._references.pop(step, None)
            if reference is not None:
                yield Frame(error_topic, time_ns,
                            {'step': step, 'error': {'x': tx - reference[0],
                                                     'y': ty - reference[1]}})
        if steps:      # references of steps the plant has passed will find no truth
            last = steps[-1]
            for step in [s for s in self._references if s <= last]:
                del self._references[step]

    def _drive(self, table) -> Iterator[Frame]:
        if not len(table):
            return
        index = self._kept(table.steps)
        topic = f'{TOPIC_PREFIX}/drive'
        for step, (ux, uy), (sx, sy), (source,) in zip(
                table.steps[index].tolist(), table['u'][index].tolist(),
                table['saturated'][index].tolist(), table['source'][index].tolist(),
                strict=True):
            yield Frame(topic, self.time_ns(step),
                        {'step': step, 'drive': {'x': ux, 'y': uy}, 'saturated_x': bool(sx),
                         'saturated_y': bool(sy), 'source': int(source)})

    def _estimates(self, table, layout: str) -> Iterator[Frame]:
        if not len(table):
            return
        index = self._kept(table.steps)
        names = [name for name in layout.split(',') if name] if layout else []
        topic = f'{TOPIC_PREFIX}/mvstc'
        for step, (health,), parameters, (trace,), prediction in zip(
                table.steps[index].tolist(), table['health'][index].tolist(),
                table['parameters'][index].tolist(),
                table['covariance_trace'][index].reshape(-1, 1).tolist(),
                _pairs(table['prediction_error'][index]), strict=True):
            yield Frame(topic, self.time_ns(step),
                        {'step': step, 'health': int(health), 'parameters': parameters,
                         'parameter_names': names, 'covariance_trace': trace,
                         'prediction_error': prediction})

    def _deadline(self, table) -> Iterator[Frame]:
        if not len(table):
            return
        index = self._kept(table.steps)
        topic = f'{TOPIC_PREFIX}/deadline'
        io = (table['io_latency_ns'][index, 0].tolist() if 'io_latency_ns' in table.columns
              else [None] * len(index))
        for step, (lateness,), (missed,), io_latency in zip(
                table.steps[index].tolist(), table['lateness_ns'][index].tolist(),
                table['missed'][index].tolist(), io, strict=True):
            message = {'step': step, 'lateness_ns': int(lateness), 'missed': bool(missed)}
            if io_latency is not None:
                message['io_latency_ns'] = int(io_latency)
            yield Frame(topic, self.time_ns(step), message)


class SdkChannels:
    """The live view's channels as foxglove-sdk channels in ``context`` (a WebSocket
    server's or an MCAP writer's): every JSON channel of :data:`CHANNELS` with its schema,
    and :data:`EVENTS_CHANNEL` as the SDK's typed ``foxglove.Log`` channel."""

    def __init__(self, context):
        import foxglove
        from foxglove.channels import LogChannel
        from foxglove.messages import Log, LogLevel, Timestamp
        self._log_type, self._timestamp = Log, Timestamp
        self._levels = {2: LogLevel.Info, 3: LogLevel.Warning, 4: LogLevel.Error}
        self.channels = {topic: foxglove.Channel(topic, schema=spec.schema, context=context)
                         for topic, spec in CHANNELS.items()}
        self.events = LogChannel(EVENTS_CHANNEL, context=context)
        self.published = 0

    def publish(self, frame: Frame) -> None:
        """Log ``frame`` on its channel at its log time."""
        if frame.topic == EVENTS_CHANNEL:
            fields = frame.payload
            sec, nsec = fields['timestamp']
            self.events.log(self._log_type(
                timestamp=self._timestamp(sec, nsec), level=self._levels[fields['level']],
                message=fields['message'], name=fields['name']), log_time=frame.log_time_ns)
        else:
            self.channels[frame.topic].log(frame.payload, log_time=frame.log_time_ns)
        self.published += 1

    def close(self) -> None:
        for channel in self.channels.values():
            channel.close()
        self.events.close()
