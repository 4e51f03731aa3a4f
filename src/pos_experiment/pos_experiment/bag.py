"""rosbag2-style MCAP bags: a writer with a rosbags-like API, and a reader (ROS-free).

A bag is a directory holding ``metadata.yaml`` and ``<name>_0.mcap``, as rosbag2's MCAP
storage (Jazzy) writes it: MCAP profile ``ros2``; one ``ros2msg`` schema per type with the
complete definition (see :mod:`pos_experiment.msgdefs`); channels with message encoding
``cdr`` and metadata ``offered_qos_profiles`` (YAML) and ``topic_type_hash`` (RIHS01); log
time = receive time, publish time = send time. At close a metadata record ``rosbag2`` with
``serialized_metadata`` repeats the bag metadata, so the bare ``.mcap`` is self-describing.

Chunks are small so that a recorder killed without warning still leaves all but the last
chunk readable; a SIGINT or SIGTERM closes the bag properly.
"""

import io
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Iterable, Iterator, List, Optional, Tuple

import yaml
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, make_reader
from mcap.writer import CompressionType, Writer
from mcap_ros2.decoder import DecoderFactory

from pos_experiment.errors import BagError
from pos_experiment.msgdefs import MessageDefinitions

__all__ = ['Connection', 'BagWriter', 'BagReader', 'qos_to_yaml', 'bag_file_path',
           'ROSBAG2_METADATA_VERSION']

ROSBAG2_METADATA_VERSION = 9  # rosbag2 in ROS 2 Jazzy
_DEFAULT_CHUNK_BYTES = 256 * 1024
_INFINITE = {'sec': 9223372036, 'nsec': 854775807}  # RMW_DURATION_INFINITE


@dataclass(frozen=True)
class Connection:
    """A topic in a bag."""

    id: int
    topic: str
    msgtype: str
    offered_qos_profiles: str = ''
    type_hash: str = ''


def qos_to_yaml(history: str, depth: int, reliability: str, durability: str) -> str:
    """``offered_qos_profiles`` text for one writer, as rosbag2 (Jazzy) serialises it.

    Policy names are rosbag2's short names: history ``keep_last``/``keep_all``, reliability
    ``reliable``/``best_effort``, durability ``volatile``/``transient_local``.
    """
    profile = {
        'history': history, 'depth': int(depth), 'reliability': reliability,
        'durability': durability, 'deadline': dict(_INFINITE), 'lifespan': dict(_INFINITE),
        'liveliness': 'automatic', 'liveliness_lease_duration': dict(_INFINITE),
        'avoid_ros_namespace_conventions': False,
    }
    return yaml.safe_dump([profile], sort_keys=False)


def bag_file_path(bag_dir: Path) -> Path:
    """Path of the (first) MCAP file of a bag directory."""
    bag_dir = Path(bag_dir)
    return bag_dir / f'{bag_dir.name}_0.mcap'


class BagWriter:
    """Writes a bag directory; use as a context manager.

    >>> with BagWriter(path) as bag:                                     # doctest: +SKIP
    ...     conn = bag.add_connection('/pos/truth', 'pos_pointing_msgs/msg/PlantTruth')
    ...     bag.write(conn, receive_time_ns, cdr_bytes, send_time_ns)

    Parameters
    ----------
    bag_dir : path
        The bag directory to create; it must not exist.
    definitions : MessageDefinitions, optional
        Where to find .msg texts (default: the ament prefixes of the environment).
    chunk_size_bytes : int
        MCAP chunk size [bytes].
    compression : str
        ``'none'`` or ``'zstd'``.
    """

    def __init__(self, bag_dir, definitions: Optional[MessageDefinitions] = None,
                 chunk_size_bytes: int = _DEFAULT_CHUNK_BYTES, compression: str = 'none'):
        self.bag_dir = Path(bag_dir)
        self.path = bag_file_path(self.bag_dir)
        self.definitions = definitions or MessageDefinitions()
        self.chunk_size_bytes = chunk_size_bytes
        if compression not in ('none', 'zstd'):
            raise BagError(f"compression = {compression!r}: allowed 'none', 'zstd'")
        self.compression = compression
        self.connections: List[Connection] = []
        self.counts: Dict[int, int] = {}
        self._schemas: Dict[str, int] = {}
        self._stream = None
        self._writer: Optional[Writer] = None
        self._first_ns: Optional[int] = None
        self._last_ns: Optional[int] = None
        self._metadata: Dict[str, Dict[str, str]] = {}

    def open(self) -> 'BagWriter':
        if self.bag_dir.exists():
            raise BagError(f'bag directory {self.bag_dir} already exists')
        self.bag_dir.mkdir(parents=True)
        self._stream = open(self.path, 'wb')
        self._writer = Writer(self._stream, chunk_size=self.chunk_size_bytes,
                              compression=(CompressionType.ZSTD if self.compression == 'zstd'
                                           else CompressionType.NONE))
        self._writer.start(profile='ros2', library='pos_experiment')
        return self

    def __enter__(self) -> 'BagWriter':
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    def add_connection(self, topic: str, msgtype: str, offered_qos_profiles: str = ''
                       ) -> Connection:
        """Register a topic; its schema is the complete ros2msg definition of ``msgtype``."""
        if msgtype not in self._schemas:
            text = self.definitions.full_text(msgtype)
            self._schemas[msgtype] = self._writer.register_schema(
                name=msgtype, encoding='ros2msg', data=text.encode('utf-8'))
        type_hash = self.definitions.type_hash(msgtype)
        metadata = {'offered_qos_profiles': offered_qos_profiles}
        if type_hash:
            metadata['topic_type_hash'] = type_hash
        channel_id = self._writer.register_channel(
            topic=topic, message_encoding='cdr', schema_id=self._schemas[msgtype],
            metadata=metadata)
        connection = Connection(channel_id, topic, msgtype, offered_qos_profiles, type_hash)
        self.connections.append(connection)
        self.counts[channel_id] = 0
        return connection

    def write(self, connection: Connection, log_time_ns: int, data: bytes,
              publish_time_ns: Optional[int] = None) -> None:
        """Write one serialized (CDR) message."""
        sequence = self.counts[connection.id]
        self._writer.add_message(
            channel_id=connection.id, log_time=int(log_time_ns), data=data,
            publish_time=int(log_time_ns if publish_time_ns is None else publish_time_ns),
            sequence=sequence)
        self.counts[connection.id] = sequence + 1
        if self._first_ns is None or log_time_ns < self._first_ns:
            self._first_ns = int(log_time_ns)
        if self._last_ns is None or log_time_ns > self._last_ns:
            self._last_ns = int(log_time_ns)

    def add_metadata(self, name: str, values: Dict[str, str]) -> None:
        """Store a named string map in the MCAP file (written at close)."""
        self._metadata[name] = {str(k): str(v) for k, v in values.items()}

    def bag_metadata(self) -> dict:
        """The rosbag2 ``metadata.yaml`` content for what was written so far."""
        start = self._first_ns or 0
        duration = (self._last_ns - self._first_ns) if self._first_ns is not None else 0
        total = sum(self.counts.values())
        topics = [{
            'topic_metadata': {
                'name': c.topic, 'type': c.msgtype, 'serialization_format': 'cdr',
                'offered_qos_profiles': c.offered_qos_profiles,
                'type_description_hash': c.type_hash,
            },
            'message_count': self.counts[c.id],
        } for c in self.connections]
        return {'rosbag2_bagfile_information': {
            'version': ROSBAG2_METADATA_VERSION,
            'storage_identifier': 'mcap',
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': total,
            'topics_with_message_count': topics,
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [self.path.name],
            'files': [{'path': self.path.name,
                       'starting_time': {'nanoseconds_since_epoch': start},
                       'duration': {'nanoseconds': duration},
                       'message_count': total}],
            'custom_data': {},
            'ros_distro': 'jazzy',
        }}

    def close(self) -> None:
        """Finish the MCAP file (summary, metadata record) and write metadata.yaml."""
        if self._writer is None:
            return
        metadata_text = yaml.safe_dump(self.bag_metadata(), sort_keys=False)
        for name, values in self._metadata.items():
            self._writer.add_metadata(name, values)
        self._writer.add_metadata('rosbag2', {'serialized_metadata': metadata_text})
        self._writer.finish()
        self._stream.close()
        self._writer = None
        temporary = self.bag_dir / 'metadata.yaml.tmp'
        temporary.write_text(metadata_text, encoding='utf-8')
        os.replace(temporary, self.bag_dir / 'metadata.yaml')


@dataclass
class DecodedMessage:
    topic: str
    log_time_ns: int
    publish_time_ns: int
    message: object


class BagReader:
    """Reads a bag directory or a bare ``.mcap`` file, decoding with mcap-ros2-support.

    Errors (missing, truncated or corrupted file) raise BagError naming the file.
    """

    def __init__(self, path):
        path = Path(path)
        self.path = bag_file_path(path) if path.is_dir() else path
        if not self.path.is_file():
            raise BagError(f'{self.path}: no such recording')

    def _open(self) -> io.BufferedReader:
        return open(self.path, 'rb')

    def summary(self):
        with self._open() as stream:
            try:
                return make_reader(stream).get_summary()
            except (McapError, EOFError, ValueError, OSError) as error:
                raise BagError(f'{self.path}: not a readable MCAP file ({error})') from None

    def message_count(self) -> Optional[int]:
        """Messages in the file from its summary (None for an unfinished file)."""
        try:
            summary = self.summary()
        except BagError:
            return None
        return summary.statistics.message_count if summary and summary.statistics else None

    def metadata(self) -> Dict[str, Dict[str, str]]:
        """The file's metadata records by name."""
        with self._open() as stream:
            try:
                return {record.name: dict(record.metadata)
                        for record in make_reader(stream).iter_metadata()}
            except (McapError, EOFError, ValueError, OSError) as error:
                raise BagError(f'{self.path}: cannot read metadata ({error})') from None

    def topic_counts(self) -> Dict[str, int]:
        """Messages per topic, counted by reading every message (works on unfinished files)."""
        counts: Dict[str, int] = {}
        for topic, _, _ in self.raw_messages():
            counts[topic] = counts.get(topic, 0) + 1
        return counts

    @staticmethod
    def _reader(stream, decoder_factories=()):
        """An indexed reader for a finished file; a linear one for a file without a valid
        summary (a recorder killed mid-run), which reads up to the damage."""
        try:
            reader = make_reader(stream, decoder_factories=list(decoder_factories))
            reader.get_summary()
            return reader
        except (McapError, EOFError, ValueError, OSError):
            stream.seek(0)
            return NonSeekingReader(stream, validate_crcs=True,
                                    decoder_factories=list(decoder_factories))

    def raw_messages(self, topics: Optional[Iterable[str]] = None
                     ) -> Iterator[Tuple[str, int, bytes]]:
        """(topic, log_time_ns, data) in file order; a damaged tail raises BagError after
        everything before it was yielded."""
        wanted = set(topics) if topics is not None else None
        with self._open() as stream:
            reader = self._reader(stream)
            try:
                for _, channel, message in reader.iter_messages(log_time_order=False):
                    if wanted is None or channel.topic in wanted:
                        yield channel.topic, message.log_time, message.data
            except (McapError, EOFError, ValueError) as error:
                raise BagError(f'{self.path}: damaged after the readable part ({error})'
                               ) from None

    def messages(self, topics: Optional[Iterable[str]] = None) -> Iterator[DecodedMessage]:
        """Decoded messages in file order."""
        wanted = list(topics) if topics is not None else None
        with self._open() as stream:
            reader = self._reader(stream, [DecoderFactory()])
            try:
                for _, channel, message, decoded in reader.iter_decoded_messages(
                        topics=wanted, log_time_order=False):
                    yield DecodedMessage(channel.topic, message.log_time,
                                         message.publish_time, decoded)
            except (McapError, EOFError, ValueError) as error:
                raise BagError(f'{self.path}: damaged after the readable part ({error})'
                               ) from None
