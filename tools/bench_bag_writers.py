"""Bag writers on the recorder's real load: the suite's BagWriter against rosbags' Writer.

    python tools/bench_bag_writers.py BAG

Replays every message of a recording (serialized CDR, as the recorder receives them) into
each writer, times the writing, and reads the result back with rosbags' AnyReader to check
that every message arrived (lossless). Prints ``name=value`` lines: messages per second of
each writer and the number read back. ``make bench`` runs it on a fresh recording.
"""

import sys
import tempfile
import time
from pathlib import Path

from rosbags.highlevel import AnyReader
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability
from rosbags.interfaces import QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from pos_recording.bag import BagReader
from pos_recording.bag_writer import BagWriter
from pos_recording.msgdefs import MessageDefinitions

__all__ = ['load_messages', 'time_suite_writer', 'time_rosbags_writer', 'main']

_INFINITE = QosTime(9223372036, 854775807)


def load_messages(bag):
    """[(topic, type name, log time ns, CDR bytes)] of every message of a recording."""
    reader = BagReader(bag)
    types = {}
    for summary in (reader.summary(f) for f in reader.files):
        for channel in summary.channels.values():
            types[channel.topic] = summary.schemas[channel.schema_id].name
    return [(topic, types[topic], log_time, data)
            for topic, log_time, data in reader.raw_messages()]


def _read_back(bag_dir: Path) -> int:
    with AnyReader([bag_dir], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        return sum(c.msgcount for c in reader.connections)


def time_suite_writer(messages, directory: Path):
    """(messages per second, messages read back) of pos_recording's BagWriter."""
    bag_dir = directory / 'suite'
    start = time.perf_counter()
    with BagWriter(bag_dir) as bag:
        connections = {}
        for topic, msgtype, log_time, data in messages:
            if topic not in connections:
                connections[topic] = bag.add_connection(topic, msgtype)
            bag.write(connections[topic], log_time, data)
    elapsed = time.perf_counter() - start
    return len(messages) / elapsed, _read_back(bag_dir)


def time_rosbags_writer(messages, directory: Path):
    """(messages per second, messages read back) of rosbags' rosbag2 Writer (MCAP, v9)."""
    bag_dir = directory / 'rosbags'
    definitions = MessageDefinitions()
    qos = Qos(QosHistory.KEEP_ALL, 0, QosReliability.RELIABLE, QosDurability.VOLATILE,
              _INFINITE, _INFINITE, QosLiveliness.AUTOMATIC, _INFINITE, False)
    start = time.perf_counter()
    with Writer(bag_dir, version=9, storage_plugin=StoragePlugin.MCAP) as bag:
        connections = {}
        for topic, msgtype, log_time, data in messages:
            if topic not in connections:
                full = msgtype if msgtype.count('/') == 2 else msgtype.replace('/', '/msg/', 1)
                connections[topic] = bag.add_connection(
                    topic, full, msgdef=definitions.full_text(msgtype),
                    rihs01=definitions.type_hash(msgtype), offered_qos_profiles=[qos])
            bag.write(connections[topic], log_time, data)
    elapsed = time.perf_counter() - start
    return len(messages) / elapsed, _read_back(bag_dir)


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print('usage: bench_bag_writers.py BAG', file=sys.stderr)
        return 2
    messages = load_messages(args[0])
    with tempfile.TemporaryDirectory() as directory:
        suite_rate, suite_count = time_suite_writer(messages, Path(directory))
        rosbags_rate, rosbags_count = time_rosbags_writer(messages, Path(directory))
    print(f'bag_writer_messages={len(messages)}')
    print(f'bag_writer_msgs_per_s_suite={suite_rate:.0f}')
    print(f'bag_writer_read_back_suite={suite_count}')
    print(f'bag_writer_msgs_per_s_rosbags={rosbags_rate:.0f}')
    print(f'bag_writer_read_back_rosbags={rosbags_count}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
