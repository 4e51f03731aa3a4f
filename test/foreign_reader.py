"""A careless tool: a node that reads every suite topic, RELIABLE and KEEP_ALL, too slowly.

``python foreign_reader.py NODE_NAME slow`` takes one message about every 20 ms (about 50
messages a second over all topics together: what a debugging script that echoes everything
does); ``... never`` creates its readers and never takes anything (a process stopped in a
debugger, a script blocked on input). Its DDS readers still accept data until their KEEP_ALL
history is full, and then acknowledge nothing more. Prints ``subscribed`` once its readers
exist; ends on SIGINT or SIGTERM. Started by the tests (test_slow_readers.py), not a node of
the suite.
"""

import signal
import sys
import time

import rclpy
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from pos_common.topics import TOPICS
from pos_recording.ros_interfaces import message_class

_SLOW_PERIOD_S = 0.02


def main(name: str, mode: str) -> int:
    if mode not in ('slow', 'never'):
        print(f'foreign_reader: mode {mode!r}: allowed slow, never', file=sys.stderr)
        return 2
    # rclpy's handler ends the loop (rclpy.ok()); without SIG_IGN it would then raise
    # KeyboardInterrupt wherever the loop was.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    rclpy.init()
    node = rclpy.create_node(name)
    taken = [0]

    def take(_message) -> None:
        taken[0] += 1
    for spec in TOPICS.values():
        # What a careless tool asks for: reliable, keep every message; the writers'
        # durability, so the latched topics are delivered from their history too.
        qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                         durability=spec.qos.durability)
        node.create_subscription(message_class(spec.type_name), spec.name, take, qos)
    executor = rclpy.executors.SingleThreadedExecutor()
    executor.add_node(node)
    print('subscribed', flush=True)
    try:
        while rclpy.ok():
            if mode == 'slow':
                executor.spin_once(timeout_sec=0.0)   # one callback at most
            time.sleep(_SLOW_PERIOD_S)
    except Exception:
        if rclpy.ok():
            raise         # not the shutdown racing the executor's wait set
    print(f'took {taken[0]} messages', flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    raise SystemExit(main(*sys.argv[1:]))
