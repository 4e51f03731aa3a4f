"""Readers that do not keep up cannot stop a run (through real processes).

Two foreign processes read every suite topic with RELIABLE + KEEP_ALL during a real run: one
takes about 50 messages a second (a careless debugging script), one never takes anything (a
tool stopped in a debugger). With keep-all writers they held the plant's measurement back
until its publish failed (the run died near step 10,000: 5,000 samples in the stalled
reader's history and 5,000 unacknowledged in the plant's). The writers now keep a bounded
history (pos_common.topics): the run completes, the recorder still holds every message, and
the run's numbers equal the ROS-free loop's bit for bit. A publish that had to wait names
the foreign readers on its topic in a ``publish_delayed`` event.
"""

import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from harness import decode_with_rosbags, executable, experiment_copy
from pos_common.errors import LockstepError
from pos_common.rcl_error import RCLError
from pos_common.topics import RECORDED_TOPICS, TOPICS
from pos_experiment.experiment import load_experiment
from pos_experiment.simulation import simulate_experiment
from pos_recording.bag import BagReader

RUN = executable('pos_experiment', 'run_experiment')
FOREIGN_READER = Path(__file__).with_name('foreign_reader.py')
FOREIGN = {'slow_reader': 'slow', 'stalled_reader': 'never'}


def test_if_foreign_readers_lag_on_every_topic_then_the_run_is_the_ros_free_loop_bit_for_bit(
        harness, tmp_path):
    experiment = experiment_copy(tmp_path, 'circle_pid', duration_s=1.2,
                                 report_window_s=[1.0, 1.2], output_dir=str(tmp_path / 'runs'))
    for name, mode in FOREIGN.items():
        harness.run(name, [sys.executable, str(FOREIGN_READER), name, mode])

    def every_topic_read_by_both() -> bool:
        return all(set(FOREIGN) <= {info.node_name for info in
                                    harness.node.get_subscriptions_info_by_topic(topic)}
                   for topic in TOPICS)
    harness.spin_until(every_topic_read_by_both, 60, 'the foreign readers on every topic')
    process = subprocess.Popen([str(RUN), str(experiment), '--quiet'], stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        output, _ = process.communicate(timeout=300)
    finally:
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
            process.wait(timeout=30)
    assert process.returncode == 0, output
    assert 'complete      the recording holds every message' in output, output
    assert 'LOST' not in output
    # Both were there all along, never ended by what they held back.
    assert all(spawned.process.poll() is None for spawned in harness.spawned)

    (bag,) = (tmp_path / 'runs').glob('circle_pid-*/circle_pid')
    nodes = decode_with_rosbags(bag)
    data, _ = simulate_experiment(load_experiment(experiment))
    assert len(nodes['u']) == 12000
    np.testing.assert_array_equal(nodes['truth'], data.truth_rad)
    np.testing.assert_array_equal(nodes['measured'], data.measured_rad)
    np.testing.assert_array_equal(nodes['u'], data.u_v)
    # The recording says what the nodes' writers offered: a bounded history.
    from mcap.reader import make_reader
    from rclpy.qos import DurabilityPolicy
    from pos_recording.replay import qos_from_yaml
    with open(next(bag.glob('*.mcap')), 'rb') as stream:
        channels = make_reader(stream).get_summary().channels.values()
    offered = {c.topic: qos_from_yaml(c.metadata['offered_qos_profiles']) for c in channels}
    assert set(offered) == set(RECORDED_TOPICS)
    for topic, profile in offered.items():
        latched = TOPICS[topic].qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
        assert profile == {'history': 'keep_last', 'depth': TOPICS[topic].qos.depth,
                           'reliability': 'reliable',
                           'durability': 'transient_local' if latched else 'volatile'}, topic
    # Bounded writer histories never wait for a reader; if a publish did wait (a reader of
    # the run's own, lagging), its event names who else reads the topic: only foreigners.
    for item in BagReader(bag).messages(['/pos/events']):
        if item.message.code == 'publish_delayed':
            text = item.message.text
            assert 'readers not of this run: ' in text, text
            named = text.split('readers not of this run: ')[1].split(' (')[0].split(', ')
            assert set(named) <= {'/' + name for name in FOREIGN}, text


class _Refusing:
    """A writer's publish() refused ``times`` times by the middleware, then taken."""

    def __init__(self, publisher, times: int):
        self._publisher = publisher
        self.refusals = times

    def publish(self, message) -> None:
        if self.refusals:
            self.refusals -= 1
            raise RCLError('cannot publish data')
        self._publisher.publish(message)


def test_if_a_publish_is_held_back_then_an_event_and_the_error_name_the_foreign_readers(
        harness, monkeypatch):
    """A member's delayed publish (the middleware's refusal, made here) is reported in a
    ``publish_delayed`` event naming the readers not of the run by the graph: a stranger's
    reader (a process of its own: another DDS participant) is named, the member's own reader
    is not; one given up names them in the node's error too."""
    import rclpy
    import pos_common.publishing as publishing
    from pos_common.events import EventReporter
    from pos_common.lockstep import ExperimentMember
    from pos_common.publishing import PublisherSet
    from pos_common.topics import EVENTS, TRUTH
    from pos_pointing_msgs.msg import Event, PlantTruth

    monkeypatch.setattr(publishing.rclpy, 'ok', lambda: True)     # its own contexts below
    contexts, nodes = [], []

    def node_of_its_own(name):
        context = rclpy.context.Context()
        rclpy.init(context=context)
        contexts.append(context)
        nodes.append(rclpy.create_node(name, context=context))
        return nodes[-1]
    try:
        member_node, stranger = node_of_its_own('member'), node_of_its_own('stranger')
        publishers = PublisherSet(member_node)
        truth = publishers.add(TRUTH, PlantTruth)
        EventReporter(member_node, publishers)
        member = ExperimentMember(member_node, publishers, lambda signal: None)
        member.step = 42
        member_node.create_subscription(PlantTruth, TRUTH, lambda m: None,
                                        TOPICS[TRUTH].reader_qos)
        stranger.create_subscription(PlantTruth, TRUTH, lambda m: None,
                                     TOPICS[TRUTH].reader_qos)
        events = []
        harness.node.create_subscription(Event, EVENTS, events.append,
                                         TOPICS[EVENTS].reader_qos)
        event_writer = next(p for p in publishers if p.topic == EVENTS)
        # Named: a reader's node name reaches the graph after the reader itself.
        harness.spin_until(lambda: sorted(info.node_name for info in
                                          member_node.get_subscriptions_info_by_topic(TRUTH))
                           == ['member', 'stranger'] and truth.matched() == 2
                           and event_writer.matched() == 1, 30, 'the readers on the graph')
        assert member.foreign_readers(TRUTH) == ['/stranger']

        truth.publisher = _Refusing(truth.publisher, 3)
        truth.publish(PlantTruth(step=1))
        assert truth.count == 1 and truth.publisher.refusals == 0
        harness.spin_until(lambda: events, 30, 'the publish_delayed event')
        (event,) = events
        assert (event.source, event.step, event.code) == ('/member', 42, 'publish_delayed')
        assert event.text.startswith(f"a publish on '{TRUTH}' was held back ")
        assert event.text.endswith('; readers not of this run: /stranger'), event.text

        monkeypatch.setattr(publishing, '_RETRY_LIMIT_S', 0.05)
        truth.publisher = _Refusing(truth.publisher, 10 ** 9)
        with pytest.raises(LockstepError, match=f"could not publish on '{TRUTH}' for 0.05 s: "
                           'cannot publish data; readers not of this run: /stranger$'):
            truth.publish(PlantTruth(step=2))
        assert truth.count == 1
        harness.spin_until(lambda: len(events) == 2, 30, 'the second event')
        assert events[1].text == (f"a publish on '{TRUTH}' was refused for 0.05 s; readers "
                                  'not of this run: /stranger (2 delays on this topic so far)')
    finally:
        # Destroyed, not left to the garbage collector: a failed test's traceback keeps
        # them alive, and their latched READY would reach the next test's recorder.
        for node in nodes:
            node.destroy_node()
        for context in contexts:
            rclpy.try_shutdown(context=context)
