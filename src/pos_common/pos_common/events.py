"""Publishing one-off events (``/pos/events``): fallbacks, load switches, parameter changes,
publishes held back by a reader that does not keep up (``publish_delayed``).

Each event carries the step it happened at, its source node, a severity, a short code and a
text, and is logged as it is published.
"""

from collections import Counter

from pos_common.lockstep import expected_run_token
from pos_common.message_constants import SEVERITY_INFO, SEVERITY_WARNING
from pos_common.publishing import PublisherSet
from pos_common.sim_time import stamp_from_ns, step_time_ns
from pos_common.topics import EVENTS

from pos_pointing_msgs.msg import Event

__all__ = ['EventReporter', 'Rejections', 'FULL_REPORTS']

FULL_REPORTS = 5
"""Rejections of one kind reported one by one; after that, one event per power of ten."""


class EventReporter:
    """The events of one node; its publisher joins the node's PublisherSet (counted), whose
    delayed publishes it reports as ``publish_delayed`` events, rate-limited per topic like
    :class:`Rejections`."""

    def __init__(self, node, publishers: PublisherSet):
        self._node = node
        self._publishers = publishers
        self._publisher = publishers.add(EVENTS, Event)
        publishers.report_delay = self._report_delay
        # Known from the start when the orchestrator started the node, so that even an event
        # before the start signal (a stranger's message refused) belongs to the run.
        self.run_token = expected_run_token()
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
        # Two call sites: rclpy refuses a second severity from one site ("Logger severity
        # cannot be changed between calls"), which killed a plant logging an INFO event
        # (the antenna mounted) and then a WARNING one (a rejected command).
        if severity:
            log.warning(f'{code}: {text}')
        else:
            log.info(f'{code}: {text}')

    def _report_delay(self, publisher, held_s: float, published: bool, readers: str,
                      count: int) -> None:
        topic = publisher.topic
        if published:
            text = (f"a publish on '{topic}' was held back {held_s:.2f} s: a reader does not "
                    f'take its messages; {readers}')
        else:
            text = f"a publish on '{topic}' was refused for {held_s:g} s; {readers}"
        if topic == EVENTS:
            # The events writer itself: an event about it would wait on the same reader.
            self._node.get_logger().warning(f'publish_delayed: {text}',
                                            throttle_duration_sec=1.0)
            return
        if published and not (count <= FULL_REPORTS or _power_of_ten(count)):
            return
        suffix = '' if count == 1 else f' ({count} delays on this topic so far)'
        member = self._publishers.member
        self.report(member.step if member is not None else 0, 'publish_delayed',
                    text + suffix, SEVERITY_WARNING)


class Rejections:
    """Inputs a node refused, counted by kind and reported as ``input_rejected`` events,
    rate-limited: the first ``FULL_REPORTS`` of a kind in full, then one at the 10th, 100th,
    1000th …, so a flood cannot stall the run; :meth:`report_totals` at the end."""

    def __init__(self, events: EventReporter):
        self._events = events
        self.counts: Counter = Counter()

    def reject(self, step: int, kind: str, text: str) -> None:
        """Count a refused input of ``kind`` (a short word) at ``step``; ``text`` says why."""
        self.counts[kind] += 1
        count = self.counts[kind]
        if count <= FULL_REPORTS or _power_of_ten(count):
            suffix = '' if count == 1 else f' ({count} {kind} rejections so far)'
            self._events.report(step, 'input_rejected', f'{text}{suffix}', SEVERITY_WARNING)

    def fill(self, message, **more: int) -> None:
        """Put the counts so far into a samples message (``rejected_kinds/counts``), with
        ``more`` counts kept elsewhere (by a core) where they are not 0."""
        counts = {**self.counts, **{kind: count for kind, count in more.items() if count}}
        kinds = sorted(counts)
        message.rejected_kinds = kinds
        message.rejected_counts = [int(counts[kind]) for kind in kinds]

    def report_totals(self, step: int) -> None:
        """One ``inputs_rejected`` event with every kind's count, if anything was refused."""
        if self.counts:
            self._events.report(step, 'inputs_rejected', ', '.join(
                f'{kind}: {count}' for kind, count in sorted(self.counts.items())),
                SEVERITY_WARNING)


def _power_of_ten(count: int) -> bool:
    while count % 10 == 0:
        count //= 10
    return count == 1
