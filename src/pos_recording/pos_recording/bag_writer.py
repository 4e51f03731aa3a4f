"""Writing rosbag2-style MCAP bags (the format: :mod:`pos_recording.bag`), with a
rosbags-like API.

Splitting follows rosbag2's ``SequentialWriter::should_split_bagfile`` (rosbag2_cpp,
Jazzy): before a message is written, the file is closed and the next one opened when the
file has reached ``max_file_size_bytes`` or the message's log time is more than
``max_file_duration_s`` after the file's first message. Each file is a complete MCAP file
(its own schemas, channels, summary and metadata records, the ``rosbag2`` record holding
the bag's metadata as of that file's close, as rosbag2 does), so any single file of a split
bag opens on its own; ``metadata.yaml`` lists every file.

Chunks are small so that a recorder killed without warning still leaves all but the last
chunk readable; a SIGINT or SIGTERM closes the bag properly.
"""

import os
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional

import yaml
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader
from mcap.writer import CompressionType, Writer

from pos_recording.bag import ROSBAG2_METADATA_VERSION, Connection, bag_file_path
from pos_recording.errors import BagError, BagWriteError
from pos_recording.msgdefs import MessageDefinitions

__all__ = ['BagWriter']

_DEFAULT_CHUNK_BYTES = 256 * 1024

@dataclass
class _FileInfo:
    """One MCAP file of a bag, for ``metadata.yaml``'s ``files`` list."""

    path: Path
    first_ns: Optional[int] = None
    last_ns: Optional[int] = None
    message_count: int = 0

    def note(self, log_time_ns: int) -> None:
        self.first_ns = log_time_ns if self.first_ns is None else min(self.first_ns,
                                                                        log_time_ns)
        self.last_ns = log_time_ns if self.last_ns is None else max(self.last_ns, log_time_ns)
        self.message_count += 1

    def as_metadata(self) -> dict:
        start = self.first_ns or 0
        duration = self.last_ns - self.first_ns if self.first_ns is not None else 0
        return {'path': self.path.name, 'starting_time': {'nanoseconds_since_epoch': start},
                'duration': {'nanoseconds': duration}, 'message_count': self.message_count}


class _RecordStream:
    """The MCAP file, written unbuffered and completely: each ``write`` is one call of the
    MCAP writer, which hands over whole records, so after a failure the file can be cut
    back to the last whole write and closed validly (:meth:`salvage`)."""

    # DataEnd (crc 0: not computed); a Footer without a summary section and the magic.
    _DATA_END = b'\x0f' + struct.pack('<QI', 4, 0)
    _FOOTER = b'\x02' + struct.pack('<QQQI', 20, 0, 0, 0) + b'\x89MCAP0\r\n'

    def __init__(self, path: Path):
        self.path = path
        self._file = open(path, 'wb', buffering=0)
        self.committed = 0          # bytes in the file after the last complete write
        self.data_end = None        # offset after the DataEnd record, once written
        self.failure: Optional[OSError] = None

    def write(self, data) -> int:
        if self.failure is not None:
            raise self.failure
        view = memoryview(data).cast('B')
        try:
            while len(view):
                written = self._file.write(view)    # may be short (a file-size limit)
                view = view[written:]
        except OSError as error:
            self.failure = error
            raise
        self.committed += len(data)
        if self.data_end is None and len(data) == len(self._DATA_END) and data[0] == 0x0F:
            self.data_end = self.committed      # the writer's finish(): DataEnd on its own
        return len(data)

    def tell(self) -> int:
        return self.committed

    def flush(self) -> None:
        pass

    def close(self) -> None:
        self._file.close()

    def salvage(self) -> None:
        """Cut the file back to the last complete write and end it with DataEnd and a
        Footer: a valid MCAP of every complete record (readers scan it; the summary and its
        index, which could not be written, are absent)."""
        end = self.committed if self.data_end is None else self.data_end
        tail = self._FOOTER if self.data_end is not None else self._DATA_END + self._FOOTER
        try:
            self._file.truncate(end)
            self._file.seek(end)
            self._file.write(tail)
        finally:
            self._file.close()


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
    max_file_size_bytes : int
        Start a new file once the current one holds this many bytes (0: never). The size
        is what has reached the file, so a file overshoots by up to one chunk.
    max_file_duration_s : float
        Start a new file for a message more than this after the file's first one
        [s of log time] (0: never).
    """

    def __init__(self, bag_dir, definitions: Optional[MessageDefinitions] = None,
                 chunk_size_bytes: int = _DEFAULT_CHUNK_BYTES, compression: str = 'none',
                 max_file_size_bytes: int = 0, max_file_duration_s: float = 0.0):
        self.bag_dir = Path(bag_dir)
        self.definitions = definitions or MessageDefinitions()
        self.chunk_size_bytes = chunk_size_bytes
        if compression not in ('none', 'zstd'):
            raise BagError(f"compression = {compression!r}: allowed 'none', 'zstd'")
        if max_file_size_bytes < 0 or max_file_duration_s < 0:
            raise BagError(f'max_file_size_bytes = {max_file_size_bytes}, max_file_duration_s '
                           f'= {max_file_duration_s}: allowed 0 (no split) or more')
        self.compression = compression
        self.max_file_size_bytes = int(max_file_size_bytes)
        self.max_file_duration_ns = int(round(max_file_duration_s * 1e9))
        self.connections: List[Connection] = []
        self.counts: Dict[int, int] = {}
        self.files: List[_FileInfo] = []
        self._schemas: Dict[str, int] = {}  # type -> schema id in the open file
        self._channel_ids: Dict[int, int] = {}  # connection id -> channel id in this file
        self._stream = None
        self._writer: Optional[Writer] = None
        self._metadata: Dict[str, Dict[str, str]] = {}
        self.custom_data: Dict[str, str] = {}

    @property
    def path(self) -> Path:
        """The MCAP file being written."""
        return self.files[-1].path

    def open(self) -> 'BagWriter':
        if self.bag_dir.exists():
            raise BagError(f'bag directory {self.bag_dir} already exists')
        self.bag_dir.mkdir(parents=True)
        self._open_file()
        return self

    def _open_file(self) -> None:
        self.files.append(_FileInfo(bag_file_path(self.bag_dir, len(self.files))))
        self._stream = _RecordStream(self.path)
        self._writer = Writer(self._stream, chunk_size=self.chunk_size_bytes,
                              compression=(CompressionType.ZSTD if self.compression == 'zstd'
                                           else CompressionType.NONE))
        self._writer.start(profile='ros2', library='pos_recording')
        self._schemas = {}
        self._channel_ids = {c.id: self._register(c) for c in self.connections}
        self._counts_at_open = dict(self.counts)

    def _register(self, connection: Connection) -> int:
        """Register ``connection``'s schema (once per file) and channel in the open file."""
        if connection.msgtype not in self._schemas:
            text = self.definitions.full_text(connection.msgtype)
            self._schemas[connection.msgtype] = self._writer.register_schema(
                name=connection.msgtype, encoding='ros2msg', data=text.encode('utf-8'))
        metadata = {'offered_qos_profiles': connection.offered_qos_profiles}
        if connection.type_hash:
            metadata['topic_type_hash'] = connection.type_hash
        return self._writer.register_channel(
            topic=connection.topic, message_encoding='cdr',
            schema_id=self._schemas[connection.msgtype], metadata=metadata)

    def _finish_file(self) -> str:
        """Close the open MCAP file; returns the metadata.yaml text written into it."""
        metadata_text = yaml.safe_dump(self.bag_metadata(), sort_keys=False)
        for name, values in self._metadata.items():
            self._writer.add_metadata(name, values)
        self._writer.add_metadata('rosbag2', {'serialized_metadata': metadata_text})
        self._writer.finish()
        self._stream.close()
        self._writer = None
        return metadata_text

    def _write_metadata_yaml(self, text: str) -> None:
        temporary = self.bag_dir / 'metadata.yaml.tmp'
        temporary.write_text(text, encoding='utf-8')
        os.replace(temporary, self.bag_dir / 'metadata.yaml')

    def _should_split(self, log_time_ns: int) -> bool:
        current = self.files[-1]
        if current.message_count == 0:
            return False
        if self.max_file_size_bytes and self._stream.tell() >= self.max_file_size_bytes:
            return True
        return bool(self.max_file_duration_ns
                    and log_time_ns - current.first_ns > self.max_file_duration_ns)

    def __enter__(self) -> 'BagWriter':
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    def add_connection(self, topic: str, msgtype: str, offered_qos_profiles: str = ''
                       ) -> Connection:
        """Register a topic; its schema is the complete ros2msg definition of ``msgtype``."""
        connection = Connection(len(self.connections) + 1, topic, msgtype,
                                offered_qos_profiles, self.definitions.type_hash(msgtype))
        self._channel_ids[connection.id] = self._register(connection)
        self.connections.append(connection)
        self.counts[connection.id] = 0
        return connection

    def write(self, connection: Connection, log_time_ns: int, data: bytes,
              publish_time_ns: Optional[int] = None) -> None:
        """Write one serialized (CDR) message (in a new file first, if it is time to split).

        Raises
        ------
        BagWriteError
            The file system refused the data (disk full, a file-size limit, an I/O error):
            the bag is then closed validly up to what was written, and takes nothing more.
        """
        if self._writer is None:
            raise BagWriteError(f'{self.bag_dir}: the recording was closed')
        log_time_ns = int(log_time_ns)
        try:
            if self._should_split(log_time_ns):
                self._write_metadata_yaml(self._finish_file())
                self._open_file()
            sequence = self.counts[connection.id]
            self._writer.add_message(
                channel_id=self._channel_ids[connection.id], log_time=log_time_ns, data=data,
                publish_time=int(log_time_ns if publish_time_ns is None else publish_time_ns),
                sequence=sequence)
        except OSError as error:
            raise self._salvage(error) from None
        self.counts[connection.id] = sequence + 1
        self.files[-1].note(log_time_ns)

    def _salvage(self, error: OSError) -> BagWriteError:
        """After a failed write: the open file cut back to its last complete record and
        ended validly, metadata.yaml written if it can be; the error to raise."""
        stream, self._writer = self._stream, None
        kept = stream.committed
        try:
            stream.salvage()
            self._recount()
            self._write_metadata_yaml(yaml.safe_dump(self.bag_metadata(), sort_keys=False))
        except (OSError, McapError):
            pass                          # the file's own tail is what matters
        reason = error.strerror or str(error)
        return BagWriteError(f'{stream.path}: cannot write ({reason}): recording stopped, '
                             f'the bag closed validly with the {kept} bytes written before')

    def add_metadata(self, name: str, values: Dict[str, str]) -> None:
        """Store a named string map in the MCAP file (written at close; of a split bag, in
        every file closed after this call)."""
        self._metadata[name] = {str(k): str(v) for k, v in values.items()}

    def set_custom_data(self, key: str, value: str) -> None:
        """Store ``key: value`` in ``metadata.yaml``'s ``custom_data`` (bag format 9), where
        rosbag2 keeps a bag's user data (``ros2 bag record --custom-data``)."""
        self.custom_data[str(key)] = str(value)

    def bag_metadata(self) -> dict:
        """The rosbag2 ``metadata.yaml`` content for what was written so far."""
        written = [f for f in self.files if f.first_ns is not None]
        start = min(f.first_ns for f in written) if written else 0
        duration = max(f.last_ns for f in written) - start if written else 0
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
            'relative_file_paths': [f.path.name for f in self.files],
            'files': [f.as_metadata() for f in self.files],
            'custom_data': dict(self.custom_data),
            'ros_distro': 'jazzy',
        }}

    def _recount(self) -> None:
        """The counts of the salvaged file from what it holds (the messages of the chunk
        that could not be written are not in it)."""
        connection_of = {channel: connection
                         for connection, channel in self._channel_ids.items()}
        counts = dict(self._counts_at_open)
        info = self.files[-1] = _FileInfo(self.files[-1].path)
        with open(info.path, 'rb') as stream:
            for _, channel, message in NonSeekingReader(stream, validate_crcs=False
                                                        ).iter_messages():
                connection = connection_of[channel.id]
                counts[connection] = counts.get(connection, 0) + 1
                info.note(message.log_time)
        self.counts = {connection: counts.get(connection, 0) for connection in self.counts}

    def close(self) -> None:
        """Finish the MCAP file (summary, metadata record) and write metadata.yaml.

        Raises
        ------
        BagWriteError
            The summary could not be written: the file is closed validly without it.
        """
        if self._writer is None:
            return
        try:
            self._write_metadata_yaml(self._finish_file())
        except OSError as error:
            raise self._salvage(error) from None
