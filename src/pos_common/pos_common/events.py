"""Publishing one-off events (``/pos/events``): fallbacks, load switches, parameter changes.

Each event carries the step it happened at, its source node, a severity, a short code and a
text, and is logged as it is published.
"""

from pos_common.message_constants import SEVERITY_INFO
from pos_common.publishing import PublisherSet
from pos_common.sim_time import stamp_from_ns, step_time_ns
from pos_common.topics import EVENTS

from pos_pointing_msgs.msg import Event

__all__ = ['EventReporter']


class EventReporter:
    """The events of one node; its publisher joins the node's PublisherSet (counted)."""

    def __init__(self, node, publishers: PublisherSet):
        self._node = node
        self._publisher = publishers.add(EVENTS, Event)
        self.run_token = 0
        self.step_period_s = 0.0

    def report(self, step: int, code: str, text: str, severity: int = SEVERITY_INFO) -> None:
        """Publish and log an event that happened at ``step``."""
        event = Event()
        stamp_from_ns(event.header.stamp, step_time_ns(step, self.step_period_s))
        event.run_token = self.run_token
        event.step = int(step)
        event.source = self._node.get_fully_qualified_name()
        event.severity = severity
        event.code = code
        event.text = text
        self._publisher.publish(event)
        log = self._node.get_logger()
        (log.warning if severity else log.info)(f'{code}: {text}')
