"""What a replay plays, and when (ROS-free): selection, remapping, offsets, schedule, QoS.

A replay publishes a recording's messages back in their log-time order. :class:`ReplayPlan`
selects the topics (all, or a list), applies remaps (``from:=to``), skips ``start_offset_s``
from the first message and stops after ``duration_s``; :meth:`ReplayPlan.schedule` gives the
wall time (relative to the start of playback) at which each message is due at ``rate``
(rate 0: as fast as subscribers acknowledge), paced by simulated time (``time_base='sim'``)
or by the recorder's wall-clock log times (``'wall'``). :func:`qos_from_yaml` reads the
``offered_qos_profiles`` rosbag2 stores per channel.
"""

import struct
from dataclasses import dataclass
from typing import Dict, Iterator, List, Optional, Sequence, Tuple

import yaml

from pos_common.topic_names import suite_topic
from pos_recording.bag import BagReader
from pos_recording.errors import BagError, RecordingConfigError

__all__ = ['ReplayPlan', 'TopicInfo', 'qos_from_yaml', 'parse_remaps', 'TIME_BASES',
           'begins_with_time', 'stamp_ns']


@dataclass(frozen=True)
class TopicInfo:
    """A recorded topic to replay: its name in the bag, where it goes, its type and QoS."""

    recorded: str
    published: str
    type_name: str
    qos: Dict[str, object]
    stamped: bool = False
    """The message begins with a time (std_msgs/Header or builtin_interfaces/Time), which
    ``time_base: sim`` paces by."""


TIME_BASES = ('sim', 'wall')


def begins_with_time(definition: str) -> bool:
    """Whether a ros2msg definition's first field is a Header or a Time (constants and
    comments skipped)."""
    for line in definition.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line or line.startswith('=' * 10):
            continue
        kind, _, rest = line.partition(' ')
        if '=' in rest:
            continue                       # a constant: not in the serialized message
        return kind in ('std_msgs/Header', 'Header', 'std_msgs/msg/Header',
                        'builtin_interfaces/Time', 'builtin_interfaces/msg/Time')
    return False


def stamp_ns(data: bytes) -> int:
    """The leading time of a CDR-serialized message that begins with one [ns]."""
    order = '<' if data[1] & 1 else '>'
    sec, nanosec = struct.unpack_from(order + 'iI', data, 4)
    return sec * 1_000_000_000 + nanosec


def qos_from_yaml(text: str) -> Dict[str, object]:
    """history, depth, reliability, durability of the first offered profile (rosbag2 YAML).

    A channel without profiles gets reliable, keep_all, volatile (what a replay publishes
    with: it keeps all whatever the recording offered).
    """
    default = {'history': 'keep_all', 'depth': 0, 'reliability': 'reliable',
               'durability': 'volatile'}
    try:
        profiles = yaml.safe_load(text) if text else None
    except yaml.YAMLError:
        profiles = None
    if not profiles or not isinstance(profiles, list) or not isinstance(profiles[0], dict):
        return default
    profile = profiles[0]
    return {key: profile.get(key, value) for key, value in default.items()}


def parse_remaps(entries: Sequence[str]) -> Dict[str, str]:
    """``['/a:=/b', ...]`` → ``{'/a': '/b'}``; empty entries are ignored."""
    remaps = {}
    for entry in entries:
        if not entry:
            continue
        source, separator, target = entry.partition(':=')
        if not separator or not source or not target:
            raise RecordingConfigError(f"parameter 'remap' entry {entry!r}: expected "
                                        "'/from:=/to'")
        remaps[source] = target
    return remaps


class ReplayPlan:
    """The messages of a bag to play (see module docstring)."""

    def __init__(self, path, topics: Optional[Sequence[str]] = None,
                 remaps: Optional[Dict[str, str]] = None, start_offset_s: float = 0.0,
                 duration_s: float = 0.0):
        self.reader = BagReader(path)
        remaps = remaps or {}
        summaries = []
        for file in self.reader.files:
            try:
                summaries.append(self.reader.summary(file))
            except BagError as error:
                raise BagError(f'{error}; not a finished recording, cannot replay it'
                               ) from None
        # Topic by topic from the first file that holds it: every file of a split bag
        # registers the same channels.
        available, schemas = {}, {}
        for summary in summaries:
            for channel in (summary.channels.values() if summary else ()):
                # By the suite's name: a namespaced run's topics are mapped back.
                topic = suite_topic(channel.topic, self.reader.namespace)
                if topic not in available:
                    available[topic] = channel
                    schemas[topic] = summary.schemas[channel.schema_id]
        if not available:
            raise BagError(f'{self.reader.path}: no channels to replay')
        wanted = list(available) if not topics or list(topics) == ['*'] else list(topics)
        missing = [t for t in wanted if t not in available]
        if missing:
            raise RecordingConfigError(f"parameter 'topics' names '{missing[0]}', which the "
                                        f"recording does not hold; it has "
                                        + ', '.join(sorted(available)))
        self.topics: Dict[str, TopicInfo] = {}
        for topic in wanted:
            channel, schema = available[topic], schemas[topic]
            self.topics[topic] = TopicInfo(
                topic, remaps.get(topic, topic), schema.name.replace('/', '/msg/', 1)
                if '/msg/' not in schema.name else schema.name,
                qos_from_yaml(channel.metadata.get('offered_qos_profiles', '')),
                begins_with_time(schema.data.decode('utf-8', errors='replace')))
        starts = [s.statistics.message_start_time for s in summaries
                  if s and s.statistics and s.statistics.message_count]
        self.first_time_ns = min(starts) if starts else 0
        self.start_offset_ns = int(round(start_offset_s * 1e9))
        self.duration_ns = int(round(duration_s * 1e9)) if duration_s > 0 else None
        self.start_ns = self.first_time_ns + self.start_offset_ns
        self.end_ns = (self.start_ns + self.duration_ns if self.duration_ns is not None
                       else None)
        self.has_clock = '/clock' in self.topics

    def messages(self) -> Iterator[Tuple[TopicInfo, int, bytes]]:
        """(topic, log_time_ns, serialized data) in log-time order, within the window."""
        wanted = list(self.topics)
        for topic, log_time, data in self.reader.raw_messages(wanted):
            if log_time < self.start_ns:
                continue
            if self.end_ns is not None and log_time > self.end_ns:
                return
            yield self.topics[topic], log_time, data

    def schedule(self, rate: float, time_base: str = 'sim'
                 ) -> Iterator[Tuple[TopicInfo, float, int, bytes]]:
        """(topic, due [s after the start of playback], time [ns], data) in recorded order.

        ``time_base='wall'`` paces by the log times (when the recorder received each
        message, in wall time); ``'sim'`` by simulated time, the recorded ``/clock`` (or,
        in a recording without one, the latest of the messages' own stamps), so a 4 s run
        replays in 4 s at rate 1 however long it took to record. With ``'sim'`` every
        other message is due with the clock message before it, and ``start_offset_s`` and
        ``duration_s`` count simulated time from the first clock. Rate 0: every message is
        due at once.
        """
        if time_base not in TIME_BASES:
            raise RecordingConfigError(f"parameter 'time_base' = {time_base!r}: allowed "
                                        + ', '.join(repr(b) for b in TIME_BASES))
        if time_base == 'wall':
            for info, log_time, data in self.messages():
                yield info, self.due_time(log_time, rate), log_time, data
            return
        # /clock, where recorded, is simulated time itself; other stamps run ahead (the
        # trajectory publishes its reference before it is due) or behind (sample blocks
        # carry their first step), so they pace only a recording without /clock.
        pacing = ({'/clock'} if self.has_clock
                  else {topic for topic, info in self.topics.items() if info.stamped})
        first = current = None
        for topic, _, data in self.reader.raw_messages(list(self.topics)):
            info = self.topics[topic]
            if topic in pacing and len(data) >= 12:
                # The latest time so far: never back.
                stamp = stamp_ns(data)
                current = stamp if current is None else max(current, stamp)
                if first is None:
                    first = current
            elapsed = 0 if first is None else current - first
            if elapsed < self.start_offset_ns:
                continue
            if self.duration_ns is not None and elapsed > self.start_offset_ns + \
                    self.duration_ns:
                return
            due = 0.0 if rate <= 0 else (elapsed - self.start_offset_ns) * 1e-9 / rate
            yield info, due, current or 0, data

    def due_time(self, log_time_ns: int, rate: float) -> float:
        """Wall seconds after the start of playback at which a message is due (0 if rate 0)."""
        if rate <= 0:
            return 0.0
        return (log_time_ns - self.start_ns) * 1e-9 / rate

    def counts(self) -> List[Tuple[str, int]]:
        """Messages per topic that the plan plays."""
        counts: Dict[str, int] = {}
        for info, _, _ in self.messages():
            counts[info.recorded] = counts.get(info.recorded, 0) + 1
        return sorted(counts.items())
