"""Taking part in a lockstep experiment: status, heartbeat and the start handshake.

Every node of an experiment composes an :class:`ExperimentMember`. It

- publishes the node's :class:`~pos_pointing_msgs.msg.ExperimentStatus` on ``/pos/status``:
  READY once wired, RUNNING heartbeats (wall-clock period) while running, FINISHED with the
  node's per-topic published counts when its part is done, FAILED with the reason;
- waits for the orchestrator's start signal (a RUNNING status that lists the experiment's
  nodes and the run length), then, before calling the node's ``on_start``, waits until every
  listed node is in the graph and every publisher of this node is matched with all the
  readers the graph shows for its topic. So the first lockstep message reaches every reader,
  and the recorder loses nothing (readiness by graph matching, not by sleeping).

Lockstep itself is driven by the step-indexed messages, never by ``/clock``.
"""

import os
import resource
import time
from typing import Callable, Optional, Sequence, Tuple

from rclpy.node import Node

from pos_common.errors import LockstepError
from pos_common.publishing import CountingPublisher, PublisherSet
from pos_common.sim_time import stamp_from_ns, step_time_ns
from pos_common.topics import STATUS, TOPICS

from pos_pointing_msgs.msg import ExperimentStatus

__all__ = ['ExperimentMember', 'StartSignal', 'is_start_signal', 'process_usage',
           'RUN_TOKEN_VARIABLE', 'expected_run_token']

RUN_TOKEN_VARIABLE = 'POS_RUN_TOKEN'
"""Environment variable through which the orchestrator gives each node it starts the run's
token: the node then takes part only in that run (its start signal, its lockstep messages),
and strays — a replayed bag, another experiment, a ``ros2 topic pub`` — are ignored."""


def expected_run_token() -> int:
    """The run token this process was started for (0: any — a node run by hand)."""
    value = os.environ.get(RUN_TOKEN_VARIABLE, '')
    return int(value) if value.isdigit() else 0

_POLL_PERIOD_S = 0.005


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
        self._on_start = on_start
        self._start_timeout_s = start_timeout_s
        # A member without lockstep outputs (the recorder) only reports READY: it must not
        # act on a start signal, not even one a replay plays back.
        self._follows_start_signal = follows_start_signal
        self._status: CountingPublisher = publishers.add(STATUS, ExperimentStatus)
        self._status_sub = node.create_subscription(
            ExperimentStatus, STATUS, self._on_status, TOPICS[STATUS].qos)
        self._signal: Optional[StartSignal] = None
        self.expected_token = expected_run_token()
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
            node.get_logger().info(f'ready; waiting for a start signal on {STATUS} '
                                   '(run_experiment sends one)')

    @property
    def signal(self) -> Optional[StartSignal]:
        return self._signal

    @property
    def running(self) -> bool:
        return self.state == ExperimentStatus.STATE_RUNNING

    def _on_status(self, message: ExperimentStatus) -> None:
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

    def _unmatched(self, wanted_nodes: Sequence[str]) -> Optional[str]:
        present = {(ns.rstrip('/') + '/' + name)
                   for name, ns in self._node.get_node_names_and_namespaces()}
        for name in wanted_nodes:
            if name not in present:
                return f"node '{name}' not in the graph"
        for publisher in self._publishers:
            readers = self._node.count_subscribers(publisher.topic)
            if publisher.matched() < readers:
                return (f"'{publisher.topic}' matched {publisher.matched()} of "
                        f'{readers} readers')
        return None

    def _poll_gate(self) -> None:
        missing = self._unmatched(self._signal.nodes)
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
