"""Replay: a recording played into a fresh recorder gives the same messages, in order."""

import subprocess

import numpy as np
import pytest
import yaml

from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from harness import ROOT, executable
from pos_analysis.signals import read_signals
from pos_analysis.summary import load_signals
from pos_common.topics import RECORDED_TOPICS, RECORDER_STATUS, TOPICS
from pos_recording.bag import BagReader
from pos_pointing_msgs.msg import ExperimentStatus
from std_srvs.srv import Trigger

RUN = executable('pos_experiment', 'run_experiment')


@pytest.fixture(scope='module')
def recording(tmp_path_factory):
    """A short circle through the nodes (0.1 s: 1000 steps, two sample blocks of 500 steps
    each per node, 100 /clock messages), run under the namespace /recorded: the bag holds
    /recorded/pos/..., and every replay below plays it back under the suite's names (the
    replay node's own namespace), mapped through the namespace stored with the run."""
    tmp = tmp_path_factory.mktemp('recording')
    document = yaml.safe_load((ROOT / 'config/experiments/circle_pid.yaml').read_text())
    section = document['experiment']
    section.update(duration_s=0.1, report_window_s=[0.0, 0.1], output_dir=str(tmp / 'runs'),
                   namespace='/recorded', publish_clock=True)
    for node in section['nodes'].values():
        node['params_file'] = str(ROOT / node['params_file'])
    for role in ('plant', 'controller'):
        section['nodes'][role]['parameters'] = {'chunk_steps': 500}
    path = tmp / 'experiment.yaml'
    path.write_text(yaml.safe_dump(document))
    subprocess.run([str(RUN), str(path), '--quiet', '--no-plots'], check=True, capture_output=True,
                   timeout=300)
    return next((tmp / 'runs').glob('circle_pid-*/circle_pid'))


def _plain(value):
    """A decoded message as nested tuples of plain values (comparable with ==)."""
    slots = getattr(type(value), '__slots__', None)
    if slots:
        return tuple((name, _plain(getattr(value, name))) for name in slots)
    if isinstance(value, (list, tuple, np.ndarray)):
        return tuple(_plain(v) for v in value)
    if isinstance(value, np.generic):
        return value.item()
    return value


def _decoded_by_topic(bag, skip_reporter=None):
    """Messages per topic decoded (mcap-ros2-support), in the order they were recorded;
    without ``skip_reporter``'s statuses. Decoded, not raw: DDS may pad a serialized
    message to a multiple of 4 bytes in transit."""
    by_topic = {}
    for item in BagReader(bag).messages():
        if item.topic == '/pos/status' and item.message.reporter == skip_reporter:
            continue
        by_topic.setdefault(item.topic, []).append(_plain(item.message))
    return by_topic


def test_if_a_bag_is_replayed_into_a_recorder_then_every_topic_is_the_same_in_order(
        harness, tmp_path, recording):
    copy = tmp_path / 'copy'
    with AnyReader([recording], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        assert {c.topic for c in reader.connections} == {
            '/clock', *(f'/recorded{topic}' for topic in RECORDED_TOPICS if topic != '/clock')}
    # Named apart from the recorded run's recorder: its own READY status is in the copy.
    # The copy is split into files of 128 KiB: the comparison reads across them.
    recorder = harness.start('pos_recording', 'recorder_node', node_name='recorder_copy',
                             params={'bag_path': str(copy),
                                     'max_bagfile_size_bytes': 128 * 1024})
    harness.wait_for_subscribers('/pos/plant/samples')
    replay = harness.start('pos_recording', 'replay_node', node_name='replay',
                           params={'bag_path': str(recording), 'rate': 0.0,
                                   'subscribers': 1, 'expand_samples': False})
    assert replay.wait(timeout=300) == 0, replay.log()
    harness.stop(recorder)
    original = _decoded_by_topic(recording)
    replayed = _decoded_by_topic(copy, '/recorder_copy')
    assert set(replayed) == set(original)
    for topic, messages in original.items():
        assert len(replayed[topic]) == len(messages), topic
        assert replayed[topic] == messages, topic      # same values, same order
    assert read_signals(copy).truth.steps.tolist() == list(range(1000))
    listed = yaml.safe_load((copy / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']['relative_file_paths']
    assert len(listed) > 1 and listed == sorted(p.name for p in copy.glob('*.mcap'))
    with AnyReader([copy], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections if c.msgcount}
    assert counts == BagReader(copy).topic_counts()
    assert counts['/pos/plant/samples'] == 2


def test_if_a_replay_expands_the_sample_blocks_then_the_per_step_messages_hold_every_value(
        harness, tmp_path, recording):
    """The per-step truth, command and diagnostics a replay publishes from the blocks,
    recorded and read back, are the recording's own values bit for bit."""
    copy = tmp_path / 'expanded'
    per_step = ['/pos/truth', '/pos/measurement', '/pos/command',
                '/pos/controller/diagnostics']
    blocks = ['/pos/plant/samples', '/pos/controller/samples']
    recorder = harness.start('pos_recording', 'recorder_node', node_name='recorder_copy',
                             params={'bag_path': str(copy), 'topics': per_step + blocks})
    harness.wait_for_subscribers('/pos/controller/diagnostics')
    replay = harness.start('pos_recording', 'replay_node', node_name='replay',
                           params={'bag_path': str(recording), 'rate': 0.0,
                                   'subscribers': 1, 'topics': blocks})
    assert replay.wait(timeout=300) == 0, replay.log()
    harness.spin_until(lambda: harness.node.count_publishers('/pos/truth') == 0, 30,
                       'the replay to leave')
    # Acknowledged by the recorder's readers is not yet written: under load its executor
    # was still taking measurements when it was stopped (the last 149 were missing).
    expected = {**{topic: 1000 for topic in per_step}, **{topic: 2 for topic in blocks}}
    counts = {}
    harness.node.create_subscription(
        ExperimentStatus, RECORDER_STATUS,
        lambda m: counts.update(zip(m.topics, m.message_counts, strict=True)),
        TOPICS[RECORDER_STATUS].reader_qos)
    harness.spin_until(lambda: counts == expected, 120, f'the recorder to write {expected}')
    harness.stop(recorder)
    assert BagReader(copy).topic_counts() == expected
    original = load_signals(recording)
    expanded = load_signals(copy, BagReader(copy).topic_counts().keys() - set(blocks))
    for signal in ('truth', 'command', 'diagnostics'):
        assert np.array_equal(expanded[signal], original[signal]), signal
    # Per step, a TiltMeasurement has the measured tilt; the raw readings stay in the block.
    assert np.array_equal(expanded['measurement'][:, :3], original['measurement'][:, :3])


def test_if_a_replay_starts_paused_then_play_next_releases_one_message_at_a_time(
        harness, recording):
    """Read by the test's own node (a KEEP_ALL reader: the replay waits for its
    acknowledgements before it exits); a recorder as the reader is the tests above."""
    from rosgraph_msgs.msg import Clock
    from pos_common.topics import CLOCK
    stamps = []
    harness.node.create_subscription(
        Clock, CLOCK, lambda m: stamps.append(m.clock.sec * 1_000_000_000 + m.clock.nanosec),
        TOPICS[CLOCK].reader_qos)
    replay = harness.start('pos_recording', 'replay_node', node_name='replay',
                           params={'bag_path': str(recording), 'rate': 0.0, 'paused': True,
                                   'topics': ['/clock'], 'subscribers': 1,
                                   'remap': ['/clock:=/clock']})
    node = harness.node
    clients = {name: node.create_client(Trigger, f'/replay/{name}')
               for name in ('play_next', 'resume')}
    harness.spin_until(lambda: all(c.service_is_ready() for c in clients.values()), 60,
                       'the replay services')
    # A lost response is sent again: a repeated play_next releases one more message, which
    # changes nothing below (resume plays the rest, and every message is checked).
    for _ in range(3):
        assert harness.call(clients['play_next'], Trigger.Request(), 'play_next').success
    assert harness.call(clients['resume'], Trigger.Request(), 'resume').success
    assert replay.wait(timeout=300) == 0, replay.log()
    harness.spin_until(lambda: len(stamps) >= 100, 30, 'the 100 /clock messages')
    harness.spin_for(0.2)                                       # nothing more comes
    assert stamps == [k * 1_000_000 for k in range(100)]       # every 10th step, in order


def test_if_the_recording_is_missing_then_the_replay_says_so_in_one_line(harness, tmp_path):
    replay = harness.start('pos_recording', 'replay_node', node_name='replay',
                           params={'bag_path': str(tmp_path / 'nothing')})
    assert replay.wait(timeout=60) == 2
    lines = [line for line in replay.log().splitlines() if line.strip()]
    assert len(lines) == 1 and 'no such recording' in lines[0], lines


def test_if_a_replay_paces_by_simulated_time_then_each_message_is_due_at_its_stamp(recording):
    """time_base sim: due = (recorded /clock − its first value) / rate, the clock decoded
    independently by the bag reader, each message due with the clock before it; wall: by
    log time."""
    from pos_recording.replay import ReplayPlan
    plan = ReplayPlan(recording)
    assert plan.topics['/clock'].stamped and plan.topics['/pos/plant/samples'].stamped
    decoded = list(BagReader(recording).messages())
    scheduled = list(plan.schedule(2.0, 'sim'))
    assert len(scheduled) == len(decoded)
    latest, first = None, None
    for item, (info, due, time_ns, _) in zip(decoded, scheduled, strict=True):
        assert info.recorded == item.topic
        if item.topic == '/clock':        # simulated time itself
            stamp = item.message.clock.sec * 1_000_000_000 + item.message.clock.nanosec
            latest = stamp if latest is None else max(latest, stamp)
            first = latest if first is None else first
        expected = 0 if latest is None else latest
        assert time_ns == expected
        assert due == pytest.approx((expected - (first or 0)) * 1e-9 / 2.0)
    # The 0.1 s run is due within 0.05 s at rate 2 in simulated time, but over its recorded
    # wall span in wall time.
    assert scheduled[-1][1] == pytest.approx(0.05, abs=1e-3)
    walls = [due for _, due, _, _ in plan.schedule(1.0, 'wall')]
    logs = [item.log_time_ns for item in decoded]
    assert max(walls) == pytest.approx((max(logs) - min(logs)) * 1e-9) and min(walls) == 0
    assert max(walls) > 0.5      # recording the 0.1 s took longer in wall time
    offset = list(ReplayPlan(recording, start_offset_s=0.05, duration_s=0.02).schedule(
        1.0, 'sim'))
    assert 0 < len(offset) < len(scheduled) / 2
    assert offset[0][2] - first >= 50_000_000 and offset[-1][2] - first <= 70_000_000
    assert offset[0][1] == 0.0
