"""Replay node: publishes a recording back onto its topics, like ``ros2 bag play``.

Every selected topic gets a publisher with the reliability and durability the recording
stores for it (``offered_qos_profiles``), keeping all whatever history was offered: its
readers pace the replay (a bounded history would drop what a slow reader has not yet
taken, and the replay publishes a block's per-step messages in bursts). It receives the
recorded serialized messages unchanged, in the recorded order. ``/clock`` (reliable) is
replayed as recorded when the bag holds it; otherwise one is generated from the messages'
times. Timing: ``rate`` × recorded speed, where recorded time is ``time_base``: ``sim``
(default), simulated time — the recorded ``/clock``, or the messages' own stamps without
one — so a 4 s run replays in 4 s at rate 1, however long it took to record; or ``wall``,
when the recorder received each message; or ``rate: 0.0`` — as fast as the subscribers
take them: the writers are reliable and keep all, a publish that finds the history full is
retried (never dropped), and playback ends only when every reader has acknowledged
everything. Also: ``loop``,
``start_offset_s``, ``duration_s``, ``topics`` (``['*']`` = all), ``remap``
(``['/from:=/to', ...]``), ``subscribers`` (wait until each topic has that many readers
before playing), ``paused``, and ``expand_samples`` (default true): each PlantSamples and
ControllerSamples block is also published as the per-step messages it holds (``/pos/truth``,
``/pos/measurement``, ``/pos/command``, ``/pos/controller/diagnostics``), which is what
``ros2 topic echo`` and Foxglove show step by step.
Parameters: :mod:`pos_recording.replay_parameters`. Services (std_srvs/Trigger):
``~/pause``, ``~/resume``, ``~/play_next`` (one message, while paused). The node exits with
status 0 when playback ends (never, with ``loop``).
"""

import time

from pos_common.node_main import run_node
from pos_common.params import NODE_OPTIONS, declare_parameters
from pos_common.publishing import publish_with_retry
from pos_common.topics import (COMMAND, CONTROLLER_SAMPLES, DIAGNOSTICS, MEASUREMENT,
                               PLANT_SAMPLES, TOPICS, TRUTH, keep_all, relative_name)
from pos_recording.errors import BagError, RecordingConfigError
from pos_recording.expansion import expand_controller_samples, expand_plant_samples
from pos_recording.replay import ReplayPlan, parse_remaps
from pos_recording.replay_parameters import PARAMETERS
from pos_recording.ros_interfaces import message_class, qos_profile
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

__all__ = ['ReplayNode', 'main']

_EXPANSIONS = {PLANT_SAMPLES: (expand_plant_samples, (TRUTH, MEASUREMENT)),
               CONTROLLER_SAMPLES: (expand_controller_samples, (COMMAND, DIAGNOSTICS))}
"""Sample-block topic → (its expansion, the per-step topics it yields)."""


class ReplayNode(Node):
    """Plays a recording (see module docstring)."""

    def __init__(self):
        super().__init__('replay', **NODE_OPTIONS)
        v = self.values = declare_parameters(self, PARAMETERS)
        if not v['bag_path']:
            raise RecordingConfigError("parameter 'bag_path' = '': a recording is required")
        try:
            remaps = parse_remaps(v['remap'])
            self.plan = ReplayPlan(v['bag_path'], v['topics'], remaps,
                                   v['start_offset_s'], v['duration_s'])
        except BagError as error:
            raise RecordingConfigError(f"parameter 'bag_path': {error}") from None
        # The suite's names (a namespaced run's mapped back by the reader) go out under this
        # node's namespace; a name remapped to goes out as given.
        def graph_name(recorded: str, published: str) -> str:
            return published if recorded in remaps else relative_name(published)
        self.publishers_by_topic = {
            info.recorded: self.create_publisher(message_class(info.type_name),
                                                 graph_name(info.recorded, info.published),
                                                 keep_all(qos_profile(info.qos)))
            for info in self.plan.topics.values()}
        # Sample blocks → the per-step messages they hold (expand_samples).
        self._expanders = {topic: expand for topic, (expand, _) in _EXPANSIONS.items()
                           if v['expand_samples'] and topic in self.plan.topics}
        self.expanded_publishers = {
            topic: self.create_publisher(message_class(TOPICS[topic].type_name),
                                         graph_name(topic, remaps.get(topic, topic)),
                                         keep_all(TOPICS[topic].qos))
            for block in self._expanders for topic in _EXPANSIONS[block][1]}
        self.clock_pub = None
        if not self.plan.has_clock:
            self.clock_pub = self.create_publisher(
                Clock, '/clock', QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        self.paused = v['paused']
        self.step_requests = 0
        self.create_service(Trigger, '~/pause', self._on_pause)
        self.create_service(Trigger, '~/resume', self._on_resume)
        self.create_service(Trigger, '~/play_next', self._on_play_next)
        self.published = 0
        files = self.plan.reader.files
        self.get_logger().info(f'replaying {len(self.publishers_by_topic)} topics from '
                               f'{files[0]}' + (f' and {len(files) - 1} more files'
                                                if len(files) > 1 else ''))

    def _on_pause(self, request, response):
        self.paused = True
        response.success, response.message = True, 'paused'
        return response

    def _on_resume(self, request, response):
        self.paused = False
        response.success, response.message = True, 'resumed'
        return response

    def _on_play_next(self, request, response):
        if not self.paused:
            response.success, response.message = False, 'not paused'
        else:
            self.step_requests += 1
            response.success, response.message = True, 'playing one message'
        return response

    def _spin(self, executor, seconds: float) -> None:
        executor.spin_once(timeout_sec=max(0.0, seconds))

    def _wait_for_readers(self, executor) -> None:
        wanted = self.values['subscribers']
        deadline = time.monotonic() + self.values['wait_timeout_s']
        publishers = (*self.publishers_by_topic.values(), *self.expanded_publishers.values())
        while wanted and not all(p.get_subscription_count() >= wanted for p in publishers):
            if time.monotonic() > deadline:
                raise TimeoutError(f'fewer than {wanted} subscriber(s) on some topic after '
                                   f"{self.values['wait_timeout_s']:g} s")
            self._spin(executor, 0.01)

    def _publish_expanded(self, info, data: bytes) -> None:
        expand = self._expanders.get(info.recorded)
        if expand is None:
            return
        block = deserialize_message(data, message_class(info.type_name))
        for topic, message in expand(block):
            publish_with_retry(self.expanded_publishers[topic], message, topic)

    def _wait_acked(self, timeout: float) -> None:
        for topic, publisher in (*self.publishers_by_topic.items(),
                                 *self.expanded_publishers.items()):
            if not publisher.wait_for_all_acked(Duration(seconds=timeout)):
                raise TimeoutError(f'{topic}: a subscriber did not acknowledge within '
                                   f'{timeout:g} s')

    def play(self, executor) -> None:
        """Play (and loop) until the end; services are answered between messages."""
        self._wait_for_readers(executor)
        rate, time_base = self.values['rate'], self.values['time_base']
        timeout = self.values['wait_timeout_s']
        while True:
            start = time.monotonic()
            for info, due_s, time_ns, data in self.plan.schedule(rate, time_base):
                while self.paused and not self.step_requests:
                    pause_began = time.monotonic()
                    self._spin(executor, 0.05)
                    start += time.monotonic() - pause_began
                if self.step_requests:
                    self.step_requests -= 1
                due = start + due_s
                while time.monotonic() < due:
                    self._spin(executor, min(0.01, due - time.monotonic()))
                publish_with_retry(self.publishers_by_topic[info.recorded], data,
                                   info.published)
                self._publish_expanded(info, data)
                if self.clock_pub is not None:
                    clock = Clock()
                    clock.clock.sec, clock.clock.nanosec = divmod(time_ns, 1_000_000_000)
                    self.clock_pub.publish(clock)
                self.published += 1
                executor.spin_once(timeout_sec=0.0)
            if not self.values['loop']:
                break
        self._wait_acked(timeout)
        self.get_logger().info(f'replayed {self.published} messages')


def main(args=None):
    return run_node(ReplayNode, args, run=lambda node, executor: node.play(executor),
                    executor_kind='single_threaded')


if __name__ == '__main__':
    raise SystemExit(main())
