"""Bags written by BagWriter open in independent readers (rosbags, mcap-ros2-support).

"""
# The CDR bytes are made by rosbags' own serializer from the installed .msg definitions:
# rclpy.serialization.serialize_message returns a buffer longer than the message (its size
# estimate), which strict readers reject; data recorded from the wire is exact (the
# end-to-end tests read real recordings with both readers).

import shutil

import numpy as np
import pytest
import yaml
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from harness import ROOT
from pos_simulation.experiment import load_experiment
from pos_experiment.rerun import extract_configuration
from pos_recording.bag import EXPERIMENT_RECORD, BagReader, qos_to_yaml
from pos_recording.bag_writer import BagWriter
from pos_recording.errors import BagError
from pos_recording.msgdefs import MessageDefinitions

QOS = qos_to_yaml('keep_all', 0, 'reliable', 'volatile')
TRUTH = 'pos_pointing_msgs/msg/PlantTruth'
MEASUREMENT = 'pos_pointing_msgs/msg/TiltMeasurement'


def _serializer():
    store = get_typestore(Stores.ROS2_JAZZY)
    definitions = MessageDefinitions()
    for name in (TRUTH, MEASUREMENT):
        store.register(get_types_from_msg(definitions.text(name), name))
    return store


def _write_bag(path, steps=50, **split):
    store = _serializer()
    Header = store.types['std_msgs/msg/Header']
    Time = store.types['builtin_interfaces/msg/Time']
    Truth, Measurement = store.types[TRUTH], store.types[MEASUREMENT]
    with BagWriter(path, chunk_size_bytes=1024, **split) as bag:
        bag.add_metadata(EXPERIMENT_RECORD, {'seed': '1'})
        truth_conn = bag.add_connection('/pos/truth', TRUTH, QOS)
        meas_conn = bag.add_connection('/pos/measurement', MEASUREMENT, QOS)
        for k in range(steps):
            header = Header(stamp=Time(sec=0, nanosec=k * 100_000), frame_id='')
            truth = Truth(header=header, step=k, theta_x_rad=k * 1e-6, theta_y_rad=-k * 1e-6,
                          omega_x_rad_s=0.0, omega_y_rad_s=0.0, u_applied_x_v=0.0,
                          u_applied_y_v=0.0, stack_voltage_v=np.full(4, 60.0),
                          hysteresis_state=np.zeros(0), hysteresis_layout='',
                          antenna_loaded=False, disturbance_x_rad=0.0,
                          disturbance_y_rad=0.0)
            measurement = Measurement(header=header, run_token=7, step=k,
                                      theta_x_rad=k * 1e-6, theta_y_rad=0.0)
            bag.write(truth_conn, 1000 + k, bytes(store.serialize_cdr(truth, TRUTH)), 900 + k)
            bag.write(meas_conn, 1000 + k, bytes(store.serialize_cdr(measurement, MEASUREMENT)),
                      900 + k)
    return path


def test_if_a_bag_is_written_then_rosbags_reads_every_message_of_our_own_types(tmp_path):
    bag_dir = _write_bag(tmp_path / 'run')
    typestore = get_typestore(Stores.ROS2_JAZZY)
    for path in (bag_dir, bag_dir / 'run_0.mcap'):
        with AnyReader([path], default_typestore=typestore) as reader:
            steps = [reader.deserialize(raw, conn.msgtype).step
                     for conn, _, raw in reader.messages()
                     if conn.topic == '/pos/truth']
            assert steps == list(range(50))
            assert {c.topic: c.msgcount for c in reader.connections} == {
                '/pos/truth': 50, '/pos/measurement': 50}


def test_if_a_bag_is_written_then_mcap_ros2_decodes_it_and_metadata_matches(tmp_path):
    bag_dir = _write_bag(tmp_path / 'run')
    reader = BagReader(bag_dir)
    decoded = [m.message for m in reader.messages(['/pos/measurement'])]
    assert [m.step for m in decoded] == list(range(50))
    assert decoded[3].theta_x_rad == pytest.approx(3e-6)
    summary = reader.summary()
    assert summary.statistics.message_count == 100
    schema = next(s for s in summary.schemas.values()
                  if s.name == 'pos_pointing_msgs/msg/TiltMeasurement')
    text = schema.data.decode()
    assert schema.encoding == 'ros2msg'
    assert '=' * 80 + '\nMSG: std_msgs/Header\n' in text
    assert '=' * 80 + '\nMSG: builtin_interfaces/Time\n' in text
    channel = next(c for c in summary.channels.values() if c.topic == '/pos/truth')
    assert channel.message_encoding == 'cdr'
    assert yaml.safe_load(channel.metadata['offered_qos_profiles'])[0]['reliability'] == \
        'reliable'
    assert channel.metadata['topic_type_hash'].startswith('RIHS01_')
    info = yaml.safe_load((bag_dir / 'metadata.yaml').read_text())
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in info['rosbag2_bagfile_information']['topics_with_message_count']}
    assert counts == {'/pos/truth': 50, '/pos/measurement': 50}
    records = reader.metadata()
    assert records['pos_experiment'] == {'seed': '1'}
    assert 'serialized_metadata' in records['rosbag2']


def test_if_a_bag_is_truncated_then_the_readable_part_reads_or_one_error_names_the_file(
        tmp_path):
    bag_dir = _write_bag(tmp_path / 'run', steps=400)
    mcap = bag_dir / 'run_0.mcap'
    cut = tmp_path / 'cut.mcap'
    shutil.copy(mcap, cut)
    data = cut.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    counts = {}
    with pytest.raises(BagError, match='cut.mcap'):
        for topic, _, _ in BagReader(cut).raw_messages():
            counts[topic] = counts.get(topic, 0) + 1
    assert counts['/pos/truth'] > 50  # everything before the damage is still there


def test_if_the_file_is_not_mcap_then_one_error_names_it(tmp_path):
    junk = tmp_path / 'junk.mcap'
    junk.write_bytes(b'not an mcap file at all')
    with pytest.raises(BagError, match='junk.mcap'):
        BagReader(junk).summary()


def _split_counts(bag_dir):
    info = yaml.safe_load((bag_dir / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    return info, [f['message_count'] for f in info['files']]


@pytest.mark.parametrize('split', [{'max_file_size_bytes': 48 * 1024},
                                   {'max_file_duration_s': 30e-9}])
def test_if_a_bag_is_split_then_every_reader_reads_all_files_in_order(tmp_path, split):
    bag_dir = _write_bag(tmp_path / 'run', steps=400, **split)
    info, per_file = _split_counts(bag_dir)
    names = info['relative_file_paths']
    assert len(names) > 2 and names == [f'run_{i}.mcap' for i in range(len(names))]
    assert sorted(p.name for p in bag_dir.glob('*.mcap')) == sorted(names)
    assert sum(per_file) == info['message_count'] == 800
    if 'max_file_duration_s' in split:
        # log times 1000, 1001, ... ns, two messages at each: a file holds 31 log times
        assert all(f['duration']['nanoseconds'] == 30 for f in info['files'][:-1])
        assert per_file[:-1] == [62] * (len(per_file) - 1)
    else:
        sizes = [(bag_dir / name).stat().st_size for name in names]
        assert all(size >= 48 * 1024 for size in sizes[:-1]), sizes
    typestore = get_typestore(Stores.ROS2_JAZZY)
    with AnyReader([bag_dir], default_typestore=typestore) as reader:
        steps = [reader.deserialize(raw, conn.msgtype).step
                 for conn, _, raw in reader.messages() if conn.topic == '/pos/truth']
    assert steps == list(range(400))
    decoded = [m.message.step for m in BagReader(bag_dir).messages(['/pos/truth'])]
    assert decoded == list(range(400))
    assert BagReader(bag_dir).message_count() == 800
    # each file is a whole MCAP file that opens alone and carries the configuration
    joined = []
    for name, count in zip(names, per_file, strict=True):
        alone = BagReader(bag_dir / name)
        assert sum(alone.topic_counts().values()) == count > 0
        joined += [m.message.step for m in alone.messages(['/pos/measurement'])]
        assert alone.metadata()['pos_experiment'] == {'seed': '1'}
    assert joined == list(range(400))
    last = yaml.safe_load(BagReader(bag_dir).metadata()['rosbag2']['serialized_metadata'])
    assert last['rosbag2_bagfile_information']['message_count'] == 800


def test_if_a_split_bag_loses_a_listed_file_then_one_error_names_it(tmp_path):
    bag_dir = _write_bag(tmp_path / 'run', steps=400, max_file_size_bytes=48 * 1024)
    (bag_dir / 'run_1.mcap').unlink()
    with pytest.raises(BagError, match=r'metadata.yaml: lists run_1.mcap, which is not in'):
        BagReader(bag_dir)


def test_if_a_split_bag_is_planned_for_replay_then_it_plays_every_file_in_order(tmp_path):
    from pos_recording.replay import ReplayPlan
    bag_dir = _write_bag(tmp_path / 'run', steps=400, max_file_duration_s=30e-9)
    plan = ReplayPlan(bag_dir, topics=['/pos/truth'], start_offset_s=100e-9,
                      duration_s=199e-9)
    assert plan.first_time_ns == 1000
    times = [log_time for _, log_time, _ in plan.messages()]
    assert times == list(range(1100, 1300))     # across 7 files of 31 log times each
    assert plan.counts() == [('/pos/truth', 200)]


def _stored_experiment_bag(path, record: bool, custom_data: bool):
    """A bag whose stored experiment is that of a run recorded before the packages split:
    its recorder was ``pos_experiment/recorder_node``."""
    experiment = yaml.safe_load((ROOT / 'config/experiments/circle_pid.yaml').read_text())
    experiment['experiment']['nodes']['recorder'].update(package='pos_experiment')
    stored = {'experiment.yaml': yaml.safe_dump(experiment), 'seed': '7',
              'params/plant.yaml': (ROOT / 'config/plant.yaml').read_text()}
    with BagWriter(path) as bag:
        if record:
            bag.add_metadata(EXPERIMENT_RECORD, stored)
        if custom_data:
            for key, value in stored.items():
                bag.set_custom_data(f'{EXPERIMENT_RECORD}.{key}', value)
        bag.add_connection('/pos/truth', TRUTH, QOS)
    return path, stored


@pytest.mark.parametrize('record, custom_data', [(True, True), (True, False), (False, True)],
                         ids=['both', 'mcap_record_only', 'custom_data_only'])
def test_if_an_experiment_is_stored_then_rerun_finds_it_and_maps_moved_executables(
        tmp_path, record, custom_data):
    bag, stored = _stored_experiment_bag(tmp_path / 'runs' / 'run-1' / 'run', record,
                                         custom_data)
    assert BagReader(bag).stored_record(EXPERIMENT_RECORD) == stored
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert ('pos_experiment.seed' in info['custom_data']) == custom_data
    experiment = extract_configuration(bag, tmp_path / 'extracted')
    config = load_experiment(experiment)
    assert config.seed == 7
    recorder = config.nodes['recorder']
    assert (recorder.package, recorder.executable) == ('pos_recording', 'recorder_node')
    assert config.nodes['plant'].params_files[0].read_text() == stored['params/plant.yaml']


_LIMITED_WRITER = """
import resource, signal, sys
sys.path.insert(0, {test_dir!r})
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)     # as the recorder does: EFBIG, not death
resource.setrlimit(resource.RLIMIT_FSIZE, ({limit}, {limit}))
from pos_recording.errors import BagWriteError
from test_bag import _write_bag
try:
    _write_bag({path!r}, steps=400)
except BagWriteError as error:
    print(error)
    sys.exit(3)
"""


@pytest.mark.parametrize('where', ['data', 'summary'])
def test_if_the_file_system_refuses_a_write_then_the_bag_is_closed_validly_so_far(tmp_path,
                                                                                where):
    """A file-size limit (RLIMIT_FSIZE, SIGXFSZ ignored: write() fails with EFBIG, as on a
    full disk) hit in the middle of the data, or while the summary is written: one error
    naming the file, and a bag that every reader reads, holding every message written before
    (contiguous steps), its metadata.yaml counting exactly those."""
    import subprocess
    import sys
    complete = _write_bag(tmp_path / 'complete', steps=400) / 'complete_0.mcap'
    size = complete.stat().st_size
    limit = size // 2 if where == 'data' else size - 60
    path = tmp_path / 'limited'
    result = subprocess.run([sys.executable, '-c', _LIMITED_WRITER.format(
        test_dir=str(ROOT / 'test'), limit=limit, path=str(path))],
        capture_output=True, text=True, timeout=120)
    assert result.returncode == 3, result.stderr
    assert f'{path}/limited_0.mcap: cannot write (File too large): recording stopped' in \
        result.stdout
    steps = [item.message.step for item in BagReader(path).messages(['/pos/truth'])]
    assert 0 < len(steps) and steps == list(range(len(steps)))
    assert len(steps) < 400 if where == 'data' else len(steps) == 400
    with AnyReader([path], default_typestore=_serializer()) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        decoded = [reader.deserialize(raw, c.msgtype).step for c, _, raw in reader.messages()
                   if c.topic == '/pos/truth']
    assert decoded == steps and counts['/pos/truth'] == len(steps)
    assert (path / 'limited_0.mcap').stat().st_size <= limit
