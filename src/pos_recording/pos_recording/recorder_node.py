"""Recorder node: writes the suite's topics into a rosbag2-style MCAP bag, losslessly.

Subscribes raw (serialized CDR, no decoding) to every recorded topic with the suite's reader
QoS (RELIABLE, KEEP_ALL), stores the suite's writer profile per topic as its offered QoS
(:mod:`pos_common.topics`), writes each message with its receive time as log time and its
source timestamp as publish time, and publishes its per-topic received counts on
``/pos/recorder/status`` (not recorded) so the orchestrator can check that nothing was
lost before it stops the run. The bag is closed (summary, ``metadata.yaml``) on SIGINT or
SIGTERM. Topics: a list, plus a regular expression, minus an exclusion expression
(:func:`select_topics`); chunks optionally zstd-compressed; the bag optionally split into
several files by size or duration. Parameters: see ``PARAMETERS``.
"""

import json
import re
import signal
import sys
from pathlib import Path

from pos_common.lockstep import ExperimentMember, expected_run_token, process_usage
from pos_common.lockstep_codec import TOKEN_AFTER_HEADER, run_token_of
from pos_common.node_main import run_node
from pos_common.params import NODE_OPTIONS, declare_parameters
from pos_common.publishing import PublisherSet
from pos_common.topics import (RECORDABLE_TOPICS, RECORDER_STATUS, TOPICS,
                               relative_name, subscribe)
from pos_common.machine import fingerprint_json
from pos_recording.bag import EXPERIMENT_RECORD
from pos_recording.bag_writer import BagWriter
from pos_recording.recorder_parameters import PARAMETERS
from pos_common.errors import LockstepError
from pos_recording.errors import BagError, BagWriteError, RecordingConfigError
from pos_pointing_msgs.msg import ExperimentStatus
from pos_recording.ros_interfaces import message_class, offered_qos_yaml
from rclpy.node import Node

__all__ = ['RecorderNode', 'main', 'PARAMETERS', 'select_topics']


def _compile(name: str, pattern: str):
    try:
        return re.compile(pattern) if pattern else None
    except re.error as error:
        raise RecordingConfigError(f"parameter '{name}' = {pattern!r}: not a regular "
                                    f'expression ({error})') from None


def select_topics(names, include_regex: str = '', exclude_regex: str = ''):
    """The suite topics to record: ``names`` plus those matching ``include_regex``, minus
    those matching ``exclude_regex`` (``re.search``), in the suite's topic order."""
    names = [n for n in names if n]
    unknown = [t for t in names if t not in RECORDABLE_TOPICS]
    if unknown:
        raise RecordingConfigError(f"parameter 'topics' names '{unknown[0]}': allowed "
                                    + ', '.join(RECORDABLE_TOPICS))
    include = _compile('topics_regex', include_regex)
    exclude = _compile('exclude_regex', exclude_regex)
    chosen = [t for t in RECORDABLE_TOPICS
              if (t in names or (include is not None and include.search(t)))
              and not (exclude is not None and exclude.search(t))]
    if not chosen:
        raise RecordingConfigError('parameters topics / topics_regex / exclude_regex select '
                                    'no topic to record')
    return chosen


class RecorderNode(Node):
    """Records the suite's topics (see module docstring)."""

    def __init__(self):
        super().__init__('recorder', **NODE_OPTIONS)
        v = self.values = declare_parameters(self, PARAMETERS)
        if not v['bag_path']:
            raise RecordingConfigError("parameter 'bag_path' = '': a bag directory is "
                                        'required')
        self.topics = select_topics(v['topics'], v['topics_regex'], v['exclude_regex'])
        extra = {}
        if v['metadata_json']:
            try:
                extra = {str(k): str(x) for k, x in json.loads(v['metadata_json']).items()}
            except (ValueError, AttributeError) as error:
                raise RecordingConfigError(
                    f"parameter 'metadata_json': not a JSON object ({error})") from None
        # What the numbers depend on besides the configuration (pos_common.machine), so that
        # a re-run can tell whether it may expect them bit for bit.
        extra.setdefault('machine', fingerprint_json())
        try:
            self.bag = BagWriter(Path(v['bag_path']), chunk_size_bytes=v['chunk_size_bytes'],
                                 compression=v['compression'],
                                 max_file_size_bytes=v['max_bagfile_size_bytes'],
                                 max_file_duration_s=v['max_bagfile_duration_s']).open()
        except (BagError, OSError) as error:
            raise RecordingConfigError(f"parameter 'bag_path': {error}") from None
        if extra:
            self.bag.add_metadata(EXPERIMENT_RECORD, extra)
            for key, value in extra.items():
                self.bag.set_custom_data(f'{EXPERIMENT_RECORD}.{key}', value)
        self.connections = {}
        self.run_counts = {}               # per topic: the messages of this run
        for topic in self.topics:
            # The bag holds the names as they are on the graph (under this node's namespace);
            # readers map them back through the namespace stored with the experiment.
            spec = TOPICS[topic]
            self.connections[topic] = self.bag.add_connection(
                self.resolve_topic_name(relative_name(topic)), spec.type_name,
                offered_qos_yaml(spec.qos))
            subscribe(self, topic, message_class(spec.type_name), self._writer_for(topic),
                      raw=True)
        self.status_publishers = PublisherSet(self)
        self.status_pub = self.status_publishers.add(RECORDER_STATUS, ExperimentStatus)
        self.create_timer(v['status_period_s'], self._publish_counts)
        self.member = ExperimentMember(self, PublisherSet(self), lambda signal: None,
                                       heartbeat_period_s=0.0, follows_start_signal=False)
        self.get_logger().info(f'recording {len(self.connections)} topics to {self.bag.path}')

    def _writer_for(self, topic: str):
        connection = self.connections[topic]
        bag = self.bag
        token = expected_run_token()
        self.run_counts[topic] = 0
        def record(data: bytes, info) -> None:
            try:
                bag.write(connection, info['received_timestamp'], data,
                          info['source_timestamp'])
            except BagWriteError as error:
                # Disk full, a file-size limit, an I/O error: the bag is closed validly up
                # to here; the node ends (exit 3) and the orchestrator reports it.
                raise LockstepError(str(error)) from None

        if not token or TOPICS[topic].type_name not in TOKEN_AFTER_HEADER:
            def write(data: bytes, info) -> None:
                record(data, info)
                self.run_counts[topic] += 1
            return write

        def write_counting_the_run(data: bytes, info) -> None:
            # Everything is recorded; the counts the orchestrator checks for completeness
            # are this run's messages (a stray's, with another token, are not the nodes').
            record(data, info)
            if run_token_of(data) == token:
                self.run_counts[topic] += 1
        return write_counting_the_run

    def _publish_counts(self) -> None:
        status = ExperimentStatus()
        status.reporter = self.get_fully_qualified_name()
        status.run_token = self.member.expected_token
        status.state = ExperimentStatus.STATE_RUNNING
        status.topics = list(self.connections)
        status.message_counts = [int(self.run_counts[topic]) for topic in self.connections]
        status.cpu_time_s, status.peak_rss_bytes = process_usage()
        self.status_pub.publish(status)

    def close(self) -> None:
        """Finalise the bag (called on shutdown, also after SIGINT/SIGTERM)."""
        try:
            self.bag.close()
        except BagWriteError as error:
            print(f'recorder_node: {error}', file=sys.stderr, flush=True)


def main(args=None):
    # A file-size limit must fail the write (EFBIG), which the bag handles, not kill the
    # process (SIGXFSZ's default) with a half-written file.
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    return run_node(RecorderNode, args, executor_kind='single_threaded')


if __name__ == '__main__':
    raise SystemExit(main())
