"""What a replay plays, and when (ROS-free): selection, remapping, offsets, schedule, QoS.

A replay publishes a recording's messages back in their log-time order. :class:`ReplayPlan`
selects the topics (all, or a list), applies remaps (``from:=to``), skips ``start_offset_s``
from the first message and stops after ``duration_s``; :meth:`ReplayPlan.due_time` gives the
wall time (relative to the start of playback) at which a message is due at ``rate``
(rate 0: as fast as subscribers acknowledge). :func:`qos_from_yaml` reads the
``offered_qos_profiles`` rosbag2 stores per channel.
"""

from dataclasses import dataclass
from typing import Dict, Iterator, List, Optional, Sequence, Tuple

import yaml

from pos_recording.bag import BagReader
from pos_recording.errors import BagError, RecordingConfigError

__all__ = ['ReplayPlan', 'TopicInfo', 'qos_from_yaml', 'parse_remaps']


@dataclass(frozen=True)
class TopicInfo:
    """A recorded topic to replay: its name in the bag, where it goes, its type and QoS."""

    recorded: str
    published: str
    type_name: str
    qos: Dict[str, object]


def qos_from_yaml(text: str) -> Dict[str, object]:
    """history, depth, reliability, durability of the first offered profile (rosbag2 YAML).

    A channel without profiles gets the suite's lockstep QoS (reliable, keep_all, volatile).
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
                if channel.topic not in available:
                    available[channel.topic] = channel
                    schemas[channel.topic] = summary.schemas[channel.schema_id]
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
                qos_from_yaml(channel.metadata.get('offered_qos_profiles', '')))
        starts = [s.statistics.message_start_time for s in summaries
                  if s and s.statistics and s.statistics.message_count]
        self.first_time_ns = min(starts) if starts else 0
        self.start_ns = self.first_time_ns + int(round(start_offset_s * 1e9))
        self.end_ns = (self.start_ns + int(round(duration_s * 1e9)) if duration_s > 0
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
