"""Live bridge node: a run on the ROS graph, live in Foxglove (``ros2 run pos_live live_bridge``).

Reads the suite's topics as the recorder does (the suite's reader QoS; the writers keep a
bounded history, so a bridge that falls behind loses its own messages and never holds the
run back): the trajectory's chunks, the plant's and the controller's sample blocks, the
events and the statuses. Each block is decoded by the recording's readers
(:func:`pos_live.channels.block_signals`) and turned into the live view's channels
(:mod:`pos_live.channels`, the same as an exported recording's), which the official
foxglove-sdk serves over the Foxglove WebSocket protocol on ``address:port``
(127.0.0.1:8765 by default), decimated as every ``live_every_steps``-th step. The server's
clock follows the run (``broadcast_time`` with the time of each plant block's last step).
Events go out as ``foxglove.Log``.

The parameters of ``parameter_nodes`` (the controller; a real-time run's loop node) are
shown and set through the SDK's parameter capability, forwarded to each node's own
parameter services (ListParameters, GetParameters, SetParameters), so a set is validated,
applied and recorded exactly as ``ros2 param set`` is; a refusal is sent to the clients as
a status naming the parameter and the node's reason, and the parameter keeps its value.
Foxglove names a parameter ``<node>.<name>`` (``/controller.mvstc.rho``).

The bridge follows one run: the token it was started for, else the orchestrator's latest
RUNNING status, else the first block it sees. It takes no part in the lockstep (no start
gate waits for it) and publishes nothing on the graph. Parameters: see
:mod:`pos_live.bridge_parameters`.
"""

import os
import threading
import time
from functools import partial
from typing import Dict, List, Optional, Sequence

from rcl_interfaces.msg import ParameterType as RosType
from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters
from rclpy.node import Node
from rclpy.parameter import Parameter as RosParameter
from rclpy.parameter import parameter_value_to_python

from pos_common.errors import ConfigError
from pos_common.lockstep import expected_run_token
from pos_common.message_constants import STATE_RUNNING
from pos_common.node_main import run_node
from pos_common.param_spec import rclpy_own_parameter
from pos_common.params import NODE_OPTIONS, declare_parameters
from pos_common.topics import EVENTS, STATUS, subscribe
from pos_live.bridge_parameters import NODE_NAME, PARAMETERS
from pos_live.channels import (BLOCK_TOPICS, EVENTS_CHANNEL, Frame, LiveFrames, SdkChannels,
                               block_signals, log_fields)
from pos_common.topic_names import CONTROLLER_SAMPLES, PLANT_SAMPLES, REFERENCE
from pos_pointing_msgs.msg import (ControllerSamples, Event, ExperimentStatus, PlantSamples,
                                   ReferenceChunk)

__all__ = ['LiveBridgeNode', 'ParameterForwarder', 'main']

_MESSAGES = {REFERENCE: ReferenceChunk, PLANT_SAMPLES: PlantSamples,
             CONTROLLER_SAMPLES: ControllerSamples}
_ORCHESTRATOR = '/orchestrator'
_RESEND_S = 1.0
"""A service may answer before it has discovered the client's response reader (rmw_fastrtps
then drops the answer): an unanswered request is sent again after this [s]. Every request
the bridge sends may be repeated (a set to the value already held records nothing)."""


class ParameterRefused(Exception):
    """A value the bridge cannot even put to the node (not of the parameter's type)."""


def _ros_value(current: RosType, value, name: str):
    """``value`` (as Foxglove sent it) in the type of the parameter (``current``: its
    rcl_interfaces type), as ``ros2 param set`` reads a number typed in."""
    kind = RosParameter.Type(current)
    try:
        if kind is RosParameter.Type.DOUBLE and isinstance(value, (int, float)) \
                and not isinstance(value, bool):
            return kind, float(value)
        if kind is RosParameter.Type.INTEGER and isinstance(value, float) \
                and value.is_integer():
            return kind, int(value)
        if kind is RosParameter.Type.DOUBLE_ARRAY and isinstance(value, list):
            return kind, [float(v) for v in value]
        RosParameter(name, kind, value)                  # raises on a wrong type
        return kind, value
    except (TypeError, ValueError):
        raise ParameterRefused(f'{value!r} is not a {kind.name.lower()}') from None


class ParameterForwarder:
    """The parameters of ``nodes`` through their own services, for the SDK's callbacks
    (called from the server's threads while the node spins in the main thread)."""

    def __init__(self, node: Node, nodes: Sequence[str], timeout_s: float):
        self.node = node
        self.timeout_s = timeout_s
        self.clients = {name: {
            'list': node.create_client(ListParameters, f'{name}/list_parameters'),
            'get': node.create_client(GetParameters, f'{name}/get_parameters'),
            'set': node.create_client(SetParameters, f'{name}/set_parameters'),
        } for name in nodes}

    def _call(self, client, request):
        deadline = time.monotonic() + self.timeout_s
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0 or not client.wait_for_service(timeout_sec=remaining):
                raise TimeoutError(f'{client.srv_name}: no answer within {self.timeout_s:g} s')
            future = client.call_async(request)
            done = threading.Event()
            future.add_done_callback(lambda _, done=done: done.set())
            if done.wait(min(_RESEND_S, max(deadline - time.monotonic(), 0.01))):
                return future.result()
            client.remove_pending_request(future)

    def values(self, node: str, names: Optional[List[str]] = None) -> Dict[str, object]:
        """name → (rcl_interfaces type, value) of ``node``'s parameters (all of its own if
        ``names`` is None)."""
        clients = self.clients[node]
        if names is None:
            listed = self._call(clients['list'], ListParameters.Request(depth=0)).result.names
            names = sorted(name for name in listed if not rclpy_own_parameter(name))
        if not names:
            return {}
        answer = self._call(clients['get'], GetParameters.Request(names=list(names)))
        return {name: (value.type, parameter_value_to_python(value))
                for name, value in zip(names, answer.values, strict=True)
                if value.type != RosType.PARAMETER_NOT_SET}

    def set(self, node: str, changes: Dict[str, object]) -> Dict[str, str]:
        """Set ``changes`` (name → value) on ``node`` through its SetParameters service, one
        by one as ``ros2 param set``; name → the reason of each refusal."""
        current = self.values(node, list(changes))
        refused, messages = {}, []
        for name, value in changes.items():
            if name not in current:
                refused[name] = f'{node} has no parameter {name!r}'
                continue
            try:
                kind, typed = _ros_value(current[name][0], value, name)
            except ParameterRefused as error:
                refused[name] = str(error)
                continue
            messages.append(RosParameter(name, kind, typed).to_parameter_msg())
        if messages:
            answer = self._call(self.clients[node]['set'],
                                SetParameters.Request(parameters=messages))
            for message, result in zip(messages, answer.results, strict=True):
                if not result.successful:
                    refused[message.name] = result.reason or 'refused'
        return refused


def _split(full_name: str, nodes: Sequence[str]):
    """(node, parameter) of a Foxglove name ``<node>.<parameter>``; None if no node of
    ``nodes`` has it."""
    node, _, name = full_name.partition('.')
    return (node, name) if node in nodes and name else None


def _listener(bridge: 'LiveBridgeNode'):
    from foxglove.websocket import ServerListener

    class Listener(ServerListener):
        def on_get_parameters(self, client, param_names, request_id=None):
            return bridge.foxglove_parameters(param_names)

        def on_set_parameters(self, client, parameters, request_id=None):
            return bridge.foxglove_set(parameters)

        def on_subscribe(self, client, channel):
            bridge.subscribed(+1)

        def on_unsubscribe(self, client, channel):
            bridge.subscribed(-1)
    return Listener()


class LiveBridgeNode(Node):
    """Serves the run to Foxglove (see module docstring)."""

    def __init__(self):
        super().__init__(NODE_NAME, **NODE_OPTIONS)
        v = self.values = declare_parameters(self, PARAMETERS)
        import foxglove
        from foxglove.websocket import Capability
        self._foxglove = foxglove
        self.parameter_nodes = [name for name in v['parameter_nodes'] if name]
        bad = [name for name in self.parameter_nodes if not name.startswith('/') or '.' in name]
        if bad:
            raise ConfigError(f"parameter 'parameter_nodes' names {bad[0]!r}: allowed fully "
                              "qualified node names ('/controller'), without dots")
        self.forwarder = ParameterForwarder(self, self.parameter_nodes,
                                            v['service_timeout_s'])
        self.frames = LiveFrames(v['live_every_steps'])
        self.foxglove_context = foxglove.Context()
        capabilities = [Capability.Time]
        if self.parameter_nodes:
            capabilities.append(Capability.Parameters)
        try:
            self.server = foxglove.start_server(
                name='pos_live', host=v['address'], port=v['port'], capabilities=capabilities,
                server_listener=_listener(self), context=self.foxglove_context,
                message_backlog_size=v['message_backlog_size'])
        except RuntimeError as error:
            raise ConfigError(f"parameters 'address' = {v['address']!r}, 'port' = "
                              f"{v['port']}: cannot serve there ({error})") from None
        self.channels = SdkChannels(self.foxglove_context)
        self.run_token = expected_run_token()
        self._token_fixed = bool(self.run_token)
        self.subscriptions_open = 0
        self.blocks = 0
        self._subscription_lock = threading.Lock()
        for topic in BLOCK_TOPICS:
            subscribe(self, topic, _MESSAGES[topic], partial(self._on_block, topic))
        subscribe(self, EVENTS, Event, self._on_event)
        subscribe(self, STATUS, ExperimentStatus, self._on_status)
        self.get_logger().info(
            f"serving Foxglove on ws://{v['address']}:{self.server.port} (every "
            f"{v['live_every_steps']} steps; parameters of "
            f"{', '.join(self.parameter_nodes) or 'no node'}; nice {os.nice(0)})")

    # -- the run -----------------------------------------------------------------------
    def _ours(self, token: int) -> bool:
        if not self.run_token and token:
            self.run_token = token          # the first block seen names the run
        return not self.run_token or token == self.run_token

    def _on_status(self, message: ExperimentStatus) -> None:
        if (not self._token_fixed and message.reporter == _ORCHESTRATOR
                and message.state == STATE_RUNNING and message.run_token
                and message.run_token != self.run_token):
            self.run_token = message.run_token            # a new run: its steps from 0
            self.frames = LiveFrames(self.values['live_every_steps'])

    def _on_block(self, topic: str, message) -> None:
        if not self._ours(message.run_token):
            return
        self.blocks += 1
        for frame in self.frames.frames(block_signals(topic, message), message.step_period_s):
            self.channels.publish(frame)
        if topic == PLANT_SAMPLES and len(message.theta_x_rad):
            last = message.start_step + len(message.theta_x_rad) - 1
            self.server.broadcast_time(self.frames.time_ns(last))

    def _on_event(self, message: Event) -> None:
        if message.run_token and not self._ours(message.run_token):
            return
        fields = log_fields(message)
        sec, nsec = fields['timestamp']
        self.channels.publish(Frame(EVENTS_CHANNEL, sec * 1_000_000_000 + nsec, fields))

    def subscribed(self, change: int) -> None:
        with self._subscription_lock:
            self.subscriptions_open += change

    # -- parameters (called from the server's threads) ---------------------------------
    def _parameter(self, node: str, name: str, kind, value):
        foxglove = self._foxglove
        hint = (foxglove.ParameterType.Float64 if kind == RosType.PARAMETER_DOUBLE else
                foxglove.ParameterType.Float64Array if kind == RosType.PARAMETER_DOUBLE_ARRAY
                else None)
        if isinstance(value, (bytes, bytearray)) or kind == RosType.PARAMETER_BYTE_ARRAY:
            value, hint = bytes(value), foxglove.ParameterType.ByteArray
        return foxglove.Parameter(f'{node}.{name}', value=value, type=hint)

    def _status(self, text: str, level_name: str, status_id: str) -> None:
        self.server.publish_status(text, getattr(self._foxglove.StatusLevel, level_name),
                                   status_id)

    def foxglove_parameters(self, full_names: List[str]) -> list:
        """The Foxglove parameters named ``full_names`` (all of every node's if empty)."""
        wanted: Dict[str, Optional[List[str]]] = {}
        if full_names:
            for full in full_names:
                split = _split(full, self.parameter_nodes)
                if split is not None:
                    wanted.setdefault(split[0], []).append(split[1])
        else:
            wanted = {node: None for node in self.parameter_nodes}
        found = []
        for node, names in wanted.items():
            try:
                values = self.forwarder.values(node, names)
            except TimeoutError as error:
                self._status(f'parameters of {node}: {error}', 'Warning', f'get:{node}')
                continue
            found += [self._parameter(node, name, kind, value)
                      for name, (kind, value) in values.items()]
        return found

    def foxglove_set(self, parameters: list) -> list:
        """Forward a set to each node's SetParameters; the values held afterwards."""
        changes: Dict[str, Dict[str, object]] = {}
        for parameter in parameters:
            split = _split(parameter.name, self.parameter_nodes)
            if split is None:
                self._status(f'{parameter.name}: refused: no node of the bridge '
                             f'({", ".join(self.parameter_nodes)}) has it', 'Error',
                             f'refused:{parameter.name}')
                continue
            changes.setdefault(split[0], {})[split[1]] = parameter.get_value()
        held = []
        for node, values in changes.items():
            try:
                refused = self.forwarder.set(node, values)
            except TimeoutError as error:
                self._status(f'set on {node}: {error}', 'Error', f'set:{node}')
                continue
            for name, reason in refused.items():
                text = f'{node}.{name} = {values[name]!r} refused: {reason}'
                self.get_logger().warning(text)
                self._status(text, 'Error', f'refused:{node}.{name}')
            held += self.foxglove_parameters([f'{node}.{name}' for name in values])
        return held

    def close(self) -> None:
        # Printed, not logged: after a SIGINT the context (and /rosout) is already shut down;
        # before the server stops, which may wait on a client that does not read.
        print(f'live_bridge: published {self.channels.published} messages from '
              f'{self.blocks} blocks (run token {self.run_token})', flush=True)
        self.server.stop()


def main(args=None):
    return run_node(LiveBridgeNode, args, executor_kind='single_threaded')


if __name__ == '__main__':
    raise SystemExit(main())
