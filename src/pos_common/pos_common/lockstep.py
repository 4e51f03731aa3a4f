"""Taking part in a lockstep experiment: status, heartbeat and the start handshake.

Every node of an experiment composes an :class:`ExperimentMember`. It

- publishes the node's :class:`~pos_pointing_msgs.msg.ExperimentStatus` on ``/pos/status``:
  READY once wired, RUNNING heartbeats (wall-clock period) while running, FINISHED with the
  node's per-topic published counts when its part is done, FAILED with the reason;
- waits for the orchestrator's start signal (a RUNNING status that lists the experiment's
  nodes and the run length), then, before calling the node's ``on_start``, waits until every
  listed node has reported with this run's token, the graph shows, for each topic this node
  publishes, the reader of every listed node that reads it, and every publisher of this node
  is matched with all the readers the graph shows for its topic. So the first lockstep
  message reaches every reader, and the recorder loses nothing (readiness by graph matching,
  not by sleeping).

Readers are recognised by their DDS identity, not by node name: each member's statuses carry
the GUID prefix that every endpoint of its process shares and the topics it subscribes to.
A stranger that takes a member's node name (a leftover process, a ``ros2 topic pub``, a node
of another run) therefore cannot make a writer start before the real reader is discovered;
only one that also copies the run's token, which is the adversary that DDS Security is for,
could.

The same identity tells who is not of the run: a reader on one of this node's topics whose
GUID prefix is none of this run's statuses' (the members', the orchestrator's) is foreign,
and a publish held back is reported naming those (:meth:`ExperimentMember.foreign_readers`,
:class:`~pos_common.publishing.PublisherSet`).

Lockstep itself is driven by the step-indexed messages, never by ``/clock``.
"""

import os
import resource
import secrets
import time
from typing import Callable, Dict, FrozenSet, List, NamedTuple, Optional, Tuple

from rclpy.node import Node

from pos_common.errors import LockstepError
from pos_common.publishing import CountingPublisher, PublisherSet, reader_names
from pos_common.sim_time import stamp_from_ns, step_time_ns
from pos_common.topics import STATUS, subscribe

from pos_pointing_msgs.msg import ExperimentStatus

__all__ = ['ExperimentMember', 'StartSignal', 'is_start_signal', 'process_usage',
           'RUN_TOKEN_VARIABLE', 'expected_run_token', 'MemberRecord', 'gid_prefix',
           'own_guid_prefix', 'GUID_PREFIX_BYTES', 'EarlyInputs', 'MAX_EARLY_INPUTS']

RUN_TOKEN_VARIABLE = 'POS_RUN_TOKEN'
"""Environment variable through which the orchestrator gives each node it starts the run's
token: the node then takes part only in that run (its start signal, its lockstep messages),
and strays — a replayed bag, another experiment, a ``ros2 topic pub`` — are ignored."""


def expected_run_token() -> int:
    """The run token this process was started for (0: any — a node run by hand)."""
    value = os.environ.get(RUN_TOKEN_VARIABLE, '')
    return int(value) if value.isdigit() else 0

_POLL_PERIOD_S = 0.005
GUID_PREFIX_BYTES = 12
"""The leading bytes of an endpoint's gid that name its DDS participant (one per process)."""
_MAX_MEMBER_RECORDS = 256     # a flood of invented reporter names cannot grow memory


class MemberRecord(NamedTuple):
    """What a member's status says about it on the graph."""

    guid_prefix: bytes
    subscribed_topics: FrozenSet[str]


def gid_prefix(endpoint_gid) -> bytes:
    """The participant part of an endpoint gid (a ``TopicEndpointInfo.endpoint_gid``)."""
    return bytes(endpoint_gid[:GUID_PREFIX_BYTES])


def own_guid_prefix(node: Node) -> bytes:
    """The GUID prefix of this node's endpoints.

    Read from a throwaway publisher on a topic name no other process has: the local graph
    learns of an endpoint when it is created, so the publisher's gid is there at once, and
    no stranger can share the name.
    """
    topic = f'/_pos_identity_{os.getpid()}_{secrets.token_hex(8)}'
    publisher = node.create_publisher(ExperimentStatus, topic, 1)
    try:
        infos = node.get_publishers_info_by_topic(topic)
    finally:
        node.destroy_publisher(publisher)
    if len(infos) != 1:
        raise LockstepError(f'cannot find this node on the graph: {len(infos)} publishers '
                            f'on its identity topic {topic}')
    return gid_prefix(infos[0].endpoint_gid)


def is_start_signal(message: ExperimentStatus) -> bool:
    """True for the orchestrator's start signal."""
    return message.state == ExperimentStatus.STATE_RUNNING and len(message.nodes) > 0


def process_usage() -> Tuple[float, int]:
    """(CPU time [s], peak resident memory [bytes]) of this process so far."""
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime, int(usage.ru_maxrss) * 1024


class StartSignal:
    """What the start signal tells a member: run token, run length, period, seed, nodes."""

    def __init__(self, message: ExperimentStatus):
        self.run_token = int(message.run_token)
        self.experiment = message.experiment
        self.total_steps = int(message.total_steps)
        self.step_period_s = float(message.step_period_s)
        self.seed = int(message.seed)
        self.nodes = tuple(message.nodes)


MAX_EARLY_INPUTS = 10_000
"""Inputs of one kind (measurements, reference chunks) a node keeps at most before the start
signal."""


class EarlyInputs:
    """Inputs of one kind that arrive before the start signal, kept for it.

    Checked as the run's inputs are, as far as they can be before the signal: a node the
    orchestrator started knows its run's token from its environment and refuses another at
    once; a node started by hand (token 0) learns it only from the signal, so keeps them,
    and its own check refuses the strangers' then. Bounded, so that a flood before the
    start cannot grow the node's memory. Every refusal is counted in ``rejections``
    (:class:`pos_common.events.Rejections`) like the run's, at step 0.

    Parameters
    ----------
    rejections : Rejections
    expected_token : int
        The run's token from the environment (:func:`expected_run_token`); 0 for any.
    what : str
        The input, for the refusal's text (``'a measurement'``).
    token_kind, early_kind : str
        The rejection kinds of another run's token and of one beyond ``limit``.
    limit : int
        How many are kept at most.
    """

    def __init__(self, rejections, expected_token: int, what: str, token_kind: str,
                 early_kind: str, limit: int):
        self._rejections = rejections
        self._expected_token = expected_token
        self._what = what
        self._token_kind = token_kind
        self._early_kind = early_kind
        self._limit = limit
        self._kept = []

    def keep(self, item, run_token: int) -> None:
        """Keep ``item`` (which carries ``run_token``) for the start, or refuse it."""
        if self._expected_token and run_token != self._expected_token:
            self._rejections.reject(0, self._token_kind, f'{self._what} with run token '
                                    f'{run_token} (this run: {self._expected_token})')
        elif len(self._kept) >= self._limit:
            self._rejections.reject(0, self._early_kind, f'{self._what} before the start '
                                    f'signal, beyond the first {self._limit}')
        else:
            self._kept.append(item)

    def take(self) -> list:
        """What was kept, in arrival order; none is kept from now on."""
        kept, self._kept = self._kept, []
        return kept


class ExperimentMember:
    """Status, heartbeat and start handshake of one node (see module docstring).

    Parameters
    ----------
    node : Node
        The node taking part.
    publishers : PublisherSet
        The node's publishers; the status publisher is added to it, so the counts in the
        FINISHED status include the status messages themselves.
    on_start : callable(StartSignal)
        Called once, when the run starts and this node's writers are matched.
    start_timeout_s : float
        Wall time allowed between the start signal and full matching [s].
    heartbeat_period_s : float
        Wall-clock period of RUNNING heartbeats [s]; 0 for none (the recorder, whose
        status must not change while the orchestrator checks its counts).
    """

    def __init__(self, node: Node, publishers: PublisherSet,
                 on_start: Callable[[StartSignal], None],
                 start_timeout_s: float = 30.0, heartbeat_period_s: float = 0.5,
                 follows_start_signal: bool = True):
        self._node = node
        self._publishers = publishers
        publishers.member = self          # names foreign readers, dates delay events
        self._on_start = on_start
        self._start_timeout_s = start_timeout_s
        # A member without lockstep outputs (the recorder) only reports READY: it must not
        # act on a start signal, not even one a replay plays back.
        self._follows_start_signal = follows_start_signal
        self._status: CountingPublisher = publishers.add(STATUS, ExperimentStatus)
        self._status_sub = subscribe(node, STATUS, ExperimentStatus, self._on_status)
        self._signal: Optional[StartSignal] = None
        self.expected_token = expected_run_token()
        self.guid_prefix = own_guid_prefix(node)
        # The members' latest records, by reporter, from statuses of this run only.
        self._records: Dict[str, MemberRecord] = {}
        self._strays_logged = False
        self._gate_deadline = 0.0
        self._gate_timer = None
        self._heartbeat = None
        if heartbeat_period_s > 0:
            self._heartbeat = node.create_timer(heartbeat_period_s, self._on_heartbeat)
            self._heartbeat.cancel()
        self.state = ExperimentStatus.STATE_STARTING
        self.step = 0
        self.step_period_s = 0.0
        self._wall_start = 0.0
        self.publish_state(ExperimentStatus.STATE_READY)
        if follows_start_signal and not self.expected_token:
            # Started by hand, not by the orchestrator: say what it is waiting for.
            node.get_logger().info('ready; waiting for a start signal on '
                                   f'{self._status.graph_topic} (run_experiment sends one)')

    @property
    def signal(self) -> Optional[StartSignal]:
        return self._signal

    @property
    def running(self) -> bool:
        return self.state == ExperimentStatus.STATE_RUNNING

    def _belongs_to_run(self, token: int) -> bool:
        if self.expected_token:
            return token == self.expected_token
        # Started by hand: the others' READY carries no token until the start signal.
        return token == 0 or (self._signal is not None and token == self._signal.run_token)

    def _remember(self, message: ExperimentStatus) -> None:
        if not message.guid_prefix or not self._belongs_to_run(int(message.run_token)):
            return
        if (message.reporter not in self._records
                and len(self._records) >= _MAX_MEMBER_RECORDS):
            return
        self._records[message.reporter] = MemberRecord(
            bytes(message.guid_prefix), frozenset(message.subscribed_topics))

    def _on_status(self, message: ExperimentStatus) -> None:
        if self._follows_start_signal:
            self._remember(message)
        if (not self._follows_start_signal or self._signal is not None
                or not is_start_signal(message)):
            return
        if self.expected_token and int(message.run_token) != self.expected_token:
            if not self._strays_logged:       # once: a flood must not flood the log
                self._strays_logged = True
                self._node.get_logger().warning(
                    f'ignoring a start signal for run token {message.run_token} from '
                    f"'{message.reporter}' (this node was started for another run)")
            return
        self._signal = StartSignal(message)
        self.step_period_s = self._signal.step_period_s
        self._gate_deadline = time.monotonic() + self._start_timeout_s
        self._gate_timer = self._node.create_timer(_POLL_PERIOD_S, self._poll_gate)

    def foreign_readers(self, graph_topic: str) -> List[str]:
        """The nodes reading ``graph_topic`` that are not of this run, by the graph
        (``/namespace/name``, sorted): readers whose GUID prefix is neither this node's nor
        that of any status of this run (a member's, the orchestrator's)."""
        run = {record.guid_prefix for record in self._records.values()}
        run.add(self.guid_prefix)
        return reader_names(self._node, graph_topic,
                            lambda info: gid_prefix(info.endpoint_gid) not in run)

    def _unmatched(self) -> Optional[str]:
        """Why this node cannot start yet, or None (see module docstring)."""
        members = []
        for name in self._signal.nodes:
            record = self._records.get(name)
            if record is None:
                return f"no status from node '{name}' of this run"
            members.append((name, record))
        for publisher in self._publishers:
            topic = publisher.graph_topic
            readers = self._node.get_subscriptions_info_by_topic(topic)
            present = {gid_prefix(info.endpoint_gid) for info in readers}
            for name, record in members:
                if topic in record.subscribed_topics and record.guid_prefix not in present:
                    return f"'{topic}': the reader of '{name}' is not yet discovered"
            if publisher.matched() < len(readers):
                return f"'{topic}' matched {publisher.matched()} of {len(readers)} readers"
        return None

    def _poll_gate(self) -> None:
        missing = self._unmatched()
        if missing is None:
            self._gate_timer.cancel()
            self._node.destroy_timer(self._gate_timer)
            self._wall_start = time.monotonic()
            self.state = ExperimentStatus.STATE_RUNNING
            if self._heartbeat is not None:
                self._heartbeat.reset()
            self._on_start(self._signal)
        elif time.monotonic() > self._gate_deadline:
            self._gate_timer.cancel()
            self.fail(f'start handshake timed out after {self._start_timeout_s:g} s: '
                      f'{missing}')

    def _stop_heartbeat(self) -> None:
        if self._heartbeat is not None:
            self._heartbeat.cancel()

    def _on_heartbeat(self) -> None:
        if self.running:
            self.publish_state(ExperimentStatus.STATE_RUNNING)

    def publish_state(self, state: int, text: str = '') -> None:
        """Publish this node's status now; the counts include this message."""
        self.state = state
        message = ExperimentStatus()
        stamp_from_ns(message.header.stamp, step_time_ns(self.step, self.step_period_s))
        message.reporter = self._node.get_fully_qualified_name()
        message.state = state
        message.step = int(self.step)
        message.run_token = self.expected_token
        if self._signal is not None:
            message.run_token = self._signal.run_token
            message.experiment = self._signal.experiment
            message.total_steps = self._signal.total_steps
            message.seed = self._signal.seed
        message.step_period_s = float(self.step_period_s)
        if self._wall_start:
            wall = time.monotonic() - self._wall_start
            message.wall_time_s = float(wall)
            if wall > 0:
                message.real_time_factor = float(self.step * self.step_period_s / wall)
        message.cpu_time_s, message.peak_rss_bytes = process_usage()
        counts = self._publishers.counts()
        counts[STATUS] += 1
        message.topics = list(counts)
        message.message_counts = [int(c) for c in counts.values()]
        message.message = text
        message.guid_prefix = list(self.guid_prefix)
        message.subscribed_topics = sorted({sub.topic_name for sub in self._node.subscriptions})
        self._remember(message)       # this node is one of the members it waits for
        self._status.publish(message)

    def finish(self) -> None:
        """Report that this node has done all its steps; heartbeats stop."""
        if self.running:
            self._stop_heartbeat()
            self.publish_state(ExperimentStatus.STATE_FINISHED)

    def fail(self, text: str) -> None:
        """Report FAILED and stop the node with a LockstepError."""
        self._stop_heartbeat()
        self.publish_state(ExperimentStatus.STATE_FAILED, text)
        raise LockstepError(text)
