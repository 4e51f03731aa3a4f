"""The transport limit of the lockstep loop: a ping-pong of the suite's messages.

    python tools/bench_pingpong.py ping|pong ROUND_TRIPS [objects|serialized] [single|events]

``ping`` publishes a TiltMeasurement and waits for the DriveCommand ``pong`` answers with,
``ROUND_TRIPS`` times, on the lockstep topics with their QoS, one executor per process;
``ping`` prints ``round_trips_per_s=...``. ``objects`` (default) sends message objects
through rclpy's conversion, with a SingleThreadedExecutor each (the reference transport of
``make bench``); ``serialized`` sends the pre-serialized CDR the plant and controller send
(:mod:`pos_common.lockstep_codec`), read raw. No computation: only the messages.
"""

import sys
import time

from pos_common.env import apply_suite_environment

apply_suite_environment()

import rclpy  # noqa: E402
from rclpy.node import Node  # noqa: E402

from pos_common.lockstep_codec import (decode_command, decode_measurement,  # noqa: E402
                                       encode_command, encode_measurement)
from pos_common.node_main import make_executor  # noqa: E402
from pos_common.topics import COMMAND, MEASUREMENT, TOPICS  # noqa: E402
from pos_pointing_msgs.msg import DriveCommand, TiltMeasurement  # noqa: E402

_WARM_UP = 500
_TIMEOUT_S = 120.0
_QUIET_S = 1.0


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else argv
    role, count = args[0], int(args[1])
    serialized = len(args) > 2 and args[2] == 'serialized'
    executor_kind = args[3] if len(args) > 3 else 'single_threaded'
    rclpy.init()
    node = Node(f'pingpong_{role}')
    qos = TOPICS[MEASUREMENT].qos
    state = {'received': 0, 'start': None}
    if role == 'pong':
        publisher = node.create_publisher(DriveCommand, COMMAND, qos)
        reply = DriveCommand()

        def on_measurement(message):
            if serialized:
                m = decode_measurement(message)
                publisher.publish(encode_command(m.sec, m.nanosec, m.run_token, m.step,
                                                 m.theta_x_rad, m.theta_y_rad, False, False,
                                                 1))
            else:
                reply.header.stamp = message.header.stamp
                reply.step = message.step
                reply.u_x_v, reply.u_y_v = message.theta_x_rad, message.theta_y_rad
                publisher.publish(reply)
            state['received'] += 1
            state['last'] = time.monotonic()
        node.create_subscription(TiltMeasurement, MEASUREMENT, on_measurement, qos,
                                 raw=serialized)
        total = count + _WARM_UP      # at least: the first message may come more than once
    else:
        publisher = node.create_publisher(TiltMeasurement, MEASUREMENT, qos)
        outgoing = TiltMeasurement()

        def send(step: int) -> None:
            if serialized:
                publisher.publish(encode_measurement(0, 0, 1, step, 1e-6, -1e-6))
            else:
                outgoing.step = step
                outgoing.theta_x_rad, outgoing.theta_y_rad = 1e-6, -1e-6
                publisher.publish(outgoing)

        def on_command(message):
            step = decode_command(message).step if serialized else message.step
            if step != state['received']:
                return            # a reply to a repeated first message
            state['received'] += 1
            if state['received'] == _WARM_UP:
                state['start'] = time.perf_counter()
            if state['received'] < count + _WARM_UP:
                send(step + 1)
        node.create_subscription(DriveCommand, COMMAND, on_command, qos, raw=serialized)
        total = count + _WARM_UP
    executor = make_executor(executor_kind)
    executor.add_node(node)
    if role == 'ping':
        deadline = time.monotonic() + _TIMEOUT_S
        while publisher.get_subscription_count() < 1 or node.count_publishers(COMMAND) < 1:
            executor.spin_once(timeout_sec=0.01)
            if time.monotonic() > deadline:
                print('bench_pingpong: no pong matched', file=sys.stderr)
                return 1
        # The first message may reach the pong before its writer has matched our reader:
        # send it again until a reply comes (replies to the repeats are ignored).
        while state['received'] == 0 and time.monotonic() < deadline:
            send(0)
            executor.spin_once(timeout_sec=0.2)
    deadline = time.monotonic() + _TIMEOUT_S
    while time.monotonic() < deadline:
        if role == 'ping' and state['received'] >= total:
            break
        if role == 'pong' and state['received'] >= total and \
                time.monotonic() - state['last'] > _QUIET_S:
            break          # the ping has had every answer
        executor.spin_once(timeout_sec=0.1)
    if role == 'ping':
        if state['received'] < total:
            print('bench_pingpong: timed out', file=sys.stderr)
            return 1
        print(f'round_trips_per_s={count / (time.perf_counter() - state["start"]):.0f}')
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
