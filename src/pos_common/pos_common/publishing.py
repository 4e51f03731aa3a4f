"""Publishing that never drops silently, and per-topic counts for the no-loss check.

On a RELIABLE/KEEP_ALL writer ``publish()`` raises when a reader lags and the history is
full; the message is then retried with a short back-off, and if it still cannot be sent
the error says which topic, instead of the sample being lost.
"""

import time
from typing import Dict

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from pos_common.errors import LockstepError
from pos_common.topics import TOPICS, relative_name

__all__ = ['CountingPublisher', 'PublisherSet', 'publish_with_retry']

_RETRY_PAUSE_S = 0.001
_RETRY_LIMIT_S = 5.0


def publish_with_retry(publisher, message, topic: str) -> None:
    """``publisher.publish(message)``, retried while a reliable keep-all history is full."""
    deadline = None
    while True:
        try:
            publisher.publish(message)
            return
        except Exception as error:
            # Only the middleware's refusal (rclpy's RCLError, not exported: "cannot publish
            # data" while the history is full) is back-pressure; a malformed message
            # (TypeError, AttributeError, ...) is a bug and raises at once.
            if type(error).__name__ != 'RCLError':
                raise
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


class CountingPublisher:
    """A publisher on one of the suite's topics that counts what it sent.

    ``topic`` is the suite's name (the key of counts); the writer is created under the
    node's namespace, its name on the graph is ``graph_topic``."""

    def __init__(self, node: Node, topic: str, message_type: type):
        spec = TOPICS[topic]
        self.topic = topic
        self.publisher = node.create_publisher(message_type, relative_name(topic), spec.qos)
        self.graph_topic = self.publisher.topic_name
        self.count = 0

    def publish(self, message) -> None:
        publish_with_retry(self.publisher, message, self.topic)
        self.count += 1

    def matched(self) -> int:
        """Number of readers matched to this writer."""
        return self.publisher.get_subscription_count()


class PublisherSet:
    """The publishers of one node, by topic, with their counts for status messages."""

    def __init__(self, node: Node):
        self._node = node
        self._publishers: Dict[str, CountingPublisher] = {}

    def add(self, topic: str, message_type: type) -> CountingPublisher:
        publisher = CountingPublisher(self._node, topic, message_type)
        self._publishers[topic] = publisher
        return publisher

    def __iter__(self):
        return iter(self._publishers.values())

    def counts(self) -> Dict[str, int]:
        return {topic: pub.count for topic, pub in self._publishers.items()}
