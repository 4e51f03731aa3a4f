"""A publish that had to wait names the foreign readers on its topic (``publish_delayed``).

The readers that do not keep up, through real processes, are in test_hostile.py's flood run
(one slow and one never-spinning reader on every topic, in the same run as the stranger's
flood): the run completes, complete, its numbers the ROS-free loop's bit for bit.
"""


import pytest

from pos_common.errors import LockstepError
from pos_common.rcl_error import RCLError
from pos_common.topics import TOPICS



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
