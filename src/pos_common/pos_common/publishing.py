"""Publishing that never drops silently, and per-topic counts for the no-loss check.

``publish()`` raises rclpy's RCLError when the middleware refuses a message (a writer with a
full KEEP_ALL history whose reader does not acknowledge: the suite's own writers keep a
bounded history and are not refused, see :mod:`pos_common.topics`; a replay's and a
benchmark's are paced by their readers). The message is then retried with a short back-off,
and if it still cannot be sent the error says which topic, instead of the sample being
lost. A publish that had to wait is reported with the readers on its topic that are not of
the run (:class:`PublisherSet`), so a careless tool holding the run back is named.
"""

import time
from collections import Counter
from typing import Callable, Dict, List, Optional

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from pos_common.errors import LockstepError
from pos_common.rcl_error import RCLError
from pos_common.topics import TOPICS, relative_name

__all__ = ['CountingPublisher', 'PublisherSet', 'publish_with_retry', 'reader_names']

_RETRY_PAUSE_S = 0.001
_RETRY_LIMIT_S = 5.0


def publish_with_retry(publisher, message, topic: str) -> float:
    """``publisher.publish(message)``, retried while the middleware refuses it.

    Returns
    -------
    float
        Wall time the message was held back, from the first try to the one that took it
        [s]; 0.0 when the first try took it.

    Raises
    ------
    LockstepError
        Still refused ``_RETRY_LIMIT_S`` after the first refusal (names ``topic``).
    ExternalShutdownException
        Refused because a SIGINT/SIGTERM shut the context down.
    """
    started = time.monotonic()
    deadline = None
    while True:
        try:
            publisher.publish(message)
            return 0.0 if deadline is None else time.monotonic() - started
        except RCLError as error:
            # Only the middleware's refusal ("cannot publish data" while the history is
            # full) is back-pressure; a malformed message (TypeError, AttributeError, ...) is
            # a bug and raises at once.
            if not rclpy.ok():
                # A SIGINT/SIGTERM shut the context down (pos_common.node_main): the node
                # is stopping, not lagging.
                raise ExternalShutdownException() from None
            now = time.monotonic()
            deadline = deadline or now + _RETRY_LIMIT_S
            if now > deadline:
                raise LockstepError(f"could not publish on '{topic}' for "
                                    f'{_RETRY_LIMIT_S:g} s: {error}') from None
            time.sleep(_RETRY_PAUSE_S)


def reader_names(node: Node, graph_topic: str,
                 keep: Optional[Callable[[object], bool]] = None) -> List[str]:
    """The nodes reading ``graph_topic`` by the graph (``/namespace/name``, sorted, once
    each), those whose ``TopicEndpointInfo`` ``keep`` accepts if given."""
    names = set()
    for info in node.get_subscriptions_info_by_topic(graph_topic):
        if keep is None or keep(info):
            namespace = info.node_namespace.rstrip('/')
            names.add(f'{namespace}/{info.node_name}')
    return sorted(names)


class CountingPublisher:
    """A publisher on one of the suite's topics that counts what it sent.

    ``topic`` is the suite's name (the key of counts); the writer is created under the
    node's namespace, its name on the graph is ``graph_topic``. A publish that had to wait,
    or was given up, is reported to ``owner`` (its :class:`PublisherSet`)."""

    def __init__(self, node: Node, topic: str, message_type: type,
                 owner: Optional['PublisherSet'] = None):
        spec = TOPICS[topic]
        self.topic = topic
        self.publisher = node.create_publisher(message_type, relative_name(topic), spec.qos)
        self.graph_topic = self.publisher.topic_name
        self.count = 0
        self._owner = owner

    def publish(self, message) -> None:
        try:
            held_s = publish_with_retry(self.publisher, message, self.topic)
        except LockstepError as error:
            if self._owner is None:
                raise
            readers = self._owner.delayed(self, _RETRY_LIMIT_S, published=False)
            raise LockstepError(f'{error}; {readers}') from None
        self.count += 1
        if held_s and self._owner is not None:
            self._owner.delayed(self, held_s, published=True)

    def matched(self) -> int:
        """Number of readers matched to this writer."""
        return self.publisher.get_subscription_count()


DelayReport = Callable[[CountingPublisher, float, bool, str, int], None]
"""``report(publisher, held_s, published, readers, count)``: a publish on ``publisher`` was
held back ``held_s`` [s] (and then taken, or given up); ``readers`` names the readers on its
topic (:meth:`PublisherSet.describe_readers`); ``count`` is the topic's delays so far."""


class PublisherSet:
    """The publishers of one node, by topic, with their counts for status messages.

    Delayed publishes are counted per topic (``delays``) and reported with the readers on
    the topic: by default in the node's log (at most once a second); the node's
    :class:`~pos_common.events.EventReporter` sets ``report_delay`` to make them events.
    The readers named are every reader on the topic, or, once the node's
    :class:`~pos_common.lockstep.ExperimentMember` sets itself as ``member``, those that are
    not of the run (its ``foreign_readers``); the member's ``step`` dates the events."""

    def __init__(self, node: Node):
        self._node = node
        self._publishers: Dict[str, CountingPublisher] = {}
        self.delays: Counter = Counter()
        self.member = None
        self.report_delay: DelayReport = self._log_delay

    def add(self, topic: str, message_type: type) -> CountingPublisher:
        publisher = CountingPublisher(self._node, topic, message_type, self)
        self._publishers[topic] = publisher
        return publisher

    def __iter__(self):
        return iter(self._publishers.values())

    def counts(self) -> Dict[str, int]:
        return {topic: pub.count for topic, pub in self._publishers.items()}

    def describe_readers(self, graph_topic: str) -> str:
        """``readers not of this run: /a, /b`` (``its readers: ...`` without a member)."""
        if self.member is None:
            return 'its readers: ' + (', '.join(reader_names(self._node, graph_topic))
                                      or 'none')
        return 'readers not of this run: ' + (
            ', '.join(self.member.foreign_readers(graph_topic)) or 'none')

    def delayed(self, publisher: CountingPublisher, held_s: float, published: bool) -> str:
        """Count and report a delayed publish; returns the readers' description."""
        self.delays[publisher.topic] += 1
        readers = self.describe_readers(publisher.graph_topic)
        self.report_delay(publisher, held_s, published, readers, self.delays[publisher.topic])
        return readers

    def _log_delay(self, publisher: CountingPublisher, held_s: float, published: bool,
                   readers: str, count: int) -> None:
        self._node.get_logger().warning(
            f"a publish on '{publisher.topic}' was held back {held_s:.2f} s "
            f'({count} so far); {readers}', throttle_duration_sec=1.0)
