"""rosbag2-style MCAP bags: the format's names and a reader (ROS-free); the writer is
:mod:`pos_recording.bag_writer`.

A bag is a directory holding ``metadata.yaml`` and ``<name>_0.mcap`` (and, when split,
``<name>_1.mcap``, ...), as rosbag2's MCAP storage (Jazzy) writes it: MCAP profile
``ros2``; one ``ros2msg`` schema per type with the complete definition (see
:mod:`pos_recording.msgdefs`); channels with message encoding ``cdr`` and metadata
``offered_qos_profiles`` (YAML) and ``topic_type_hash`` (RIHS01); log time = receive time,
publish time = send time. At close a metadata record ``rosbag2`` with
``serialized_metadata`` repeats the bag metadata, so the bare ``.mcap`` is self-describing.
"""

import re
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Iterable, Iterator, List, Optional, Tuple

import yaml
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk
from mcap_ros2.decoder import DecoderFactory
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from pos_common.topic_names import in_namespace, suite_topic
from pos_recording.errors import BagError

__all__ = ['Connection', 'BagReader', 'qos_to_yaml', 'bag_file_path',
           'ROSBAG2_METADATA_VERSION', 'EXPERIMENT_RECORD']

ROSBAG2_METADATA_VERSION = 9  # rosbag2 in ROS 2 Jazzy
EXPERIMENT_RECORD = 'pos_experiment'
"""Name of the MCAP metadata record (and prefix of the ``custom_data`` keys) holding the
experiment as run: ``experiment.yaml``, every params file, the seed, the suite's version."""
# What the mcap library raises on a damaged or truncated file: its own errors, and the
# struct and EOF errors of a record cut in the middle.
_DAMAGE_ERRORS = (McapError, EOFError, ValueError, struct.error)
_READ_ERRORS = _DAMAGE_ERRORS + (OSError,)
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


def bag_file_path(bag_dir: Path, index: int = 0) -> Path:
    """Path of MCAP file number ``index`` of a bag directory."""
    bag_dir = Path(bag_dir)
    return bag_dir / f'{bag_dir.name}_{index}.mcap'


_SCHEMA_DELIMITER = re.compile(r'\n?={80}\nMSG: (\S+)\n')


class _ArrayDecoder:
    """Decodes CDR messages with rosbags, by the schemas the MCAP file carries: arrays of
    numbers come as numpy arrays (read from the bytes at once, not number by number as
    mcap-ros2-support does: some fifty times faster on a recording's sample blocks), the
    same values bit for bit."""

    def __init__(self):
        self._store = get_typestore(Stores.EMPTY)
        self._known: Dict[str, str] = {}       # schema name -> rosbags type name

    def decode(self, schema, data: bytes):
        name = self._known.get(schema.name)
        if name is None:
            name = self._register(schema)
        return self._store.deserialize_cdr(data, name)

    def _register(self, schema) -> str:
        if schema.encoding != 'ros2msg':
            raise BagError(f'schema {schema.name}: encoding {schema.encoding!r}, expected '
                           "'ros2msg'")
        text = schema.data.decode('utf-8')
        parts = _SCHEMA_DELIMITER.split(text)
        types = {}
        for type_name, definition in [(schema.name, parts[0]),
                                      *zip(parts[1::2], parts[2::2], strict=True)]:
            if '/msg/' not in type_name:               # 'pkg/Type' as ROS writes it
                package, _, short = type_name.partition('/')
                type_name = f'{package}/msg/{short}'
            if type_name not in self._store.types:
                types.update(get_types_from_msg(definition, type_name))
        self._store.register(types)
        name = schema.name if '/msg/' in schema.name else schema.name.replace('/', '/msg/', 1)
        self._known[schema.name] = name
        return name


@dataclass
class DecodedMessage:
    topic: str
    log_time_ns: int
    publish_time_ns: int
    message: object


def _bag_info(bag_dir: Path) -> Optional[dict]:
    """``rosbag2_bagfile_information`` of ``bag_dir/metadata.yaml`` (None without one)."""
    path = bag_dir / 'metadata.yaml'
    if not path.is_file():
        return None
    try:
        return yaml.safe_load(path.read_text(encoding='utf-8'))['rosbag2_bagfile_information']
    except (yaml.YAMLError, TypeError, KeyError, UnicodeDecodeError) as error:
        raise BagError(f'{path}: not a rosbag2 metadata file ({error!r})') from None


def _bag_files(bag_dir: Path) -> List[Path]:
    """The MCAP files of a bag directory in order: ``<name>_<N>.mcap`` by N.

    The files on disk are taken (not only those ``metadata.yaml`` lists), so that a split
    recording killed before it wrote its last ``metadata.yaml`` still reads to its end; a
    file that ``metadata.yaml`` lists but that is gone is an error.
    """
    pattern = re.compile(re.escape(bag_dir.name) + r'_(\d+)\.mcap')
    found = sorted((int(m.group(1)), p) for p in bag_dir.iterdir()
                   if (m := pattern.fullmatch(p.name)))
    files = [p for _, p in found]
    info = _bag_info(bag_dir)
    if info is not None:
        metadata_path = bag_dir / 'metadata.yaml'
        try:
            listed = list(info['relative_file_paths'])
        except (TypeError, KeyError) as error:
            raise BagError(f'{metadata_path}: not a rosbag2 metadata file ({error!r})'
                           ) from None
        missing = [name for name in listed if not (bag_dir / name).is_file()]
        if missing:
            raise BagError(f'{metadata_path}: lists {missing[0]}, which is not in the bag '
                           'directory')
        files += [bag_dir / name for name in listed if bag_dir / name not in files]
    if not files:
        raise BagError(f'{bag_dir}: no such recording (no {bag_dir.name}_0.mcap)')
    return files


class BagReader:
    """Reads a bag directory (one or several MCAP files) or a bare ``.mcap`` file, decoding
    with mcap-ros2-support.

    Topics are named as the suite names them (``/pos/...``): a run under a namespace holds
    ``/stage_a/pos/...``, and the reader maps those names back (and the names asked for
    forth) through the namespace stored with the experiment.

    Errors (missing, truncated or corrupted file) raise BagError naming the file.
    """

    def __init__(self, path):
        path = Path(path)
        if path.is_dir():
            self.files = _bag_files(path)
        elif path.is_file():
            self.files = [path]
        else:
            raise BagError(f'{path}: no such recording')
        self.path = self.files[0]
        self._experiment: Optional[Dict[str, str]] = None

    @property
    def experiment_record(self) -> Dict[str, str]:
        """The experiment stored with the recording (:data:`EXPERIMENT_RECORD`), read once."""
        if self._experiment is None:
            self._experiment = self.stored_record(EXPERIMENT_RECORD)
        return self._experiment

    @property
    def experiment_section(self) -> dict:
        """The ``experiment:`` section of the experiment file stored with the recording (as
        the run read it), {} if none or not a mapping."""
        try:
            document = yaml.safe_load(self.experiment_record.get('experiment.yaml', '') or '{}')
        except yaml.YAMLError:
            return {}
        section = document.get('experiment', {}) if isinstance(document, dict) else {}
        return section if isinstance(section, dict) else {}

    @property
    def namespace(self) -> str:
        """The namespace the recorded run had ('' for none or not stored)."""
        try:
            return self.experiment_record.get('namespace', '')
        except BagError:
            return ''                  # unreadable metadata: the names as recorded

    def _wanted(self, topics: Optional[Iterable[str]]):
        if topics is None:
            return None
        return [in_namespace(topic, self.namespace) for topic in topics]

    def summary(self, file: Optional[Path] = None):
        """The MCAP summary of ``file`` (default: the first file)."""
        file = self.path if file is None else file
        with open(file, 'rb') as stream:
            try:
                return make_reader(stream).get_summary()
            except _READ_ERRORS as error:
                raise BagError(f'{file}: not a readable MCAP file ({error})') from None

    def message_count(self) -> Optional[int]:
        """Messages in the bag from the files' summaries (None if a file is unfinished)."""
        total = 0
        for file in self.files:
            try:
                summary = self.summary(file)
            except BagError:
                return None
            if not summary or not summary.statistics:
                return None
            total += summary.statistics.message_count
        return total

    def metadata(self) -> Dict[str, Dict[str, str]]:
        """The metadata records by name; of a split bag, the last file's where files differ
        (its ``rosbag2`` record describes the whole bag)."""
        records: Dict[str, Dict[str, str]] = {}
        for file in self.files:
            with open(file, 'rb') as stream:
                try:
                    records.update({record.name: dict(record.metadata)
                                    for record in make_reader(stream).iter_metadata()})
                except _READ_ERRORS as error:
                    raise BagError(f'{file}: cannot read metadata ({error})') from None
        return records

    def bag_info(self) -> Optional[dict]:
        """``rosbag2_bagfile_information`` of the bag's ``metadata.yaml`` (None without one)."""
        return _bag_info(self.files[0].parent)

    def stored_record(self, name: str) -> Dict[str, str]:
        """The string map stored as MCAP metadata record ``name``, or else the entries
        ``<name>.<key>`` of ``metadata.yaml``'s ``custom_data``; empty if neither has it."""
        record = self.metadata().get(name)
        if record:
            return record
        custom = (self.bag_info() or {}).get('custom_data') or {}
        prefix = name + '.'
        return {key[len(prefix):]: value for key, value in custom.items()
                if key.startswith(prefix)}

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
        except _READ_ERRORS:
            stream.seek(0)
            return NonSeekingReader(stream, validate_crcs=True,
                                    decoder_factories=list(decoder_factories))

    def _records(self, topics: Optional[Iterable[str]]):
        """(file, schema, channel, message) of every message on ``topics`` (names as
        recorded; None: all) in file order, file after file, one chunk in memory at a time.

        (mcap's indexed ``iter_messages(log_time_order=False)`` reads every chunk of a file
        before it yields the first message — the whole file in memory —, so a finished
        file's chunks are read here one after the other from its chunk index, skipping
        those without a wanted topic; an unfinished file is read linearly.) A damaged tail
        raises BagError after everything before it was yielded."""
        wanted = set(topics) if topics is not None else None
        for file in self.files:
            with open(file, 'rb') as stream:
                reader = self._reader(stream)
                try:
                    summary = (reader.get_summary() if not isinstance(reader, NonSeekingReader)
                               else None)
                    if summary is None or not summary.chunk_indexes:
                        stream.seek(0)
                        for schema, channel, message in NonSeekingReader(
                                stream, validate_crcs=True).iter_messages(
                                    None if wanted is None else sorted(wanted),
                                    log_time_order=False):
                            yield file, schema, channel, message
                        continue
                    ids = {cid for cid, channel in summary.channels.items()
                           if wanted is None or channel.topic in wanted}
                    for index in sorted(summary.chunk_indexes,
                                        key=lambda c: c.chunk_start_offset):
                        if not ids.intersection(index.message_index_offsets):
                            continue
                        stream.seek(index.chunk_start_offset + 1 + 8)
                        chunk = Chunk.read(ReadDataStream(stream))
                        for record in breakup_chunk(chunk, validate_crc=True):
                            if isinstance(record, Message) and record.channel_id in ids:
                                channel = summary.channels[record.channel_id]
                                yield (file, summary.schemas.get(channel.schema_id), channel,
                                       record)
                except _DAMAGE_ERRORS as error:
                    raise BagError(f'{file}: damaged after the readable part ({error})'
                                   ) from None

    def raw_messages(self, topics: Optional[Iterable[str]] = None
                     ) -> Iterator[Tuple[str, int, bytes]]:
        """(topic, log_time_ns, data) in file order, file after file; a damaged tail raises
        BagError after everything before it was yielded."""
        namespace = self.namespace
        for _, _, channel, message in self._records(self._wanted(topics)):
            yield suite_topic(channel.topic, namespace), message.log_time, message.data

    def messages(self, topics: Optional[Iterable[str]] = None,
                 numpy_arrays: bool = False) -> Iterator[DecodedMessage]:
        """Decoded messages in file order, file after file.

        With ``numpy_arrays``, decoded by rosbags (:class:`_ArrayDecoder`): arrays of
        numbers as numpy arrays, message types as rosbags' dataclasses; else by
        mcap-ros2-support (arrays as lists, ``uint8[]`` as bytes)."""
        namespace = self.namespace
        arrays = _ArrayDecoder() if numpy_arrays else None
        factory = DecoderFactory()
        decoders: Dict[Tuple[Path, int], object] = {}
        for file, schema, channel, message in self._records(self._wanted(topics)):
            try:
                if arrays is not None:
                    decoded = arrays.decode(schema, message.data)
                else:
                    key = (file, channel.schema_id)
                    if key not in decoders:
                        decoders[key] = factory.decoder_for(channel.message_encoding, schema)
                    decoded = decoders[key](message.data)
            except _DAMAGE_ERRORS + (IndexError, KeyError) as error:
                raise BagError(f'{file}: message on {channel.topic} at log time '
                               f'{message.log_time} ns cannot be decoded ({error!r})') from None
            yield DecodedMessage(suite_topic(channel.topic, namespace), message.log_time,
                                 message.publish_time, decoded)
