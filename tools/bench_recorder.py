"""The recorder's lossless throughput on the suite's messages.

    python tools/bench_recorder.py COUNT

Starts the installed recorder node, publishes COUNT messages of the recorded mix of a run
(``/clock`` messages, with a full MVSTC-sized ``ControllerSamples`` block every 100th) as
fast as the reliable keep-all writers take them, and waits until the recorder's status
reports every one of them; prints ``recorder_msgs_per_s=...`` (messages over the time from
the first publish to the last one recorded). Fails if a message is missing.
"""

import subprocess
import sys
import tempfile
import time
from pathlib import Path

from pos_common.env import apply_suite_environment, child_environment

apply_suite_environment()

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402

from pos_common.publishing import publish_with_retry  # noqa: E402
from pos_common.samples import float64_array  # noqa: E402
from pos_common.topics import (CLOCK, CONTROLLER_SAMPLES, RECORDER_STATUS,  # noqa: E402
                               TOPICS, keep_all)
from pos_pointing_msgs.msg import ControllerSamples, ExperimentStatus  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
_TIMEOUT_S = 300.0


def _block() -> ControllerSamples:
    block = ControllerSamples()
    steps = 1000
    block.u_x_v = block.u_y_v = float64_array(np.linspace(-1, 1, steps))
    block.saturated_x = block.saturated_y = [False] * steps
    block.diagnostics_step = list(range(steps))
    block.reference_x_rad = block.reference_y_rad = float64_array(np.zeros(steps))
    block.terms = float64_array(np.ones(steps * 10))
    block.parameters = float64_array(np.ones(steps * 18))
    block.covariance_diagonal = float64_array(np.ones(steps * 9))
    return block


def main(argv=None) -> int:
    count = int((sys.argv[1:] if argv is None else argv)[0])
    with tempfile.TemporaryDirectory() as directory:
        bag = Path(directory) / 'bench'
        recorder = subprocess.Popen(
            [str(ROOT / 'install/pos_recording/lib/pos_recording/recorder_node'),
             '--ros-args', '-p', f'bag_path:={bag}', '-p', f"topics:=['{CLOCK}', "
             f"'{CONTROLLER_SAMPLES}']", '-p', 'status_period_s:=0.05'],
            env=child_environment(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        rclpy.init()
        node = Node('bench_recorder_feed')
        received = {}

        def on_status(status: ExperimentStatus) -> None:
            received.update(zip(status.topics, status.message_counts, strict=True))
        node.create_subscription(ExperimentStatus, RECORDER_STATUS, on_status,
                                 TOPICS[RECORDER_STATUS].qos)
        # Keeping all, so that the recorder paces the feed (the nodes' bounded histories
        # would drop what it has not yet taken, at this speed).
        clock_pub = node.create_publisher(Clock, CLOCK, keep_all(TOPICS[CLOCK].qos))
        block_pub = node.create_publisher(ControllerSamples, CONTROLLER_SAMPLES,
                                          keep_all(TOPICS[CONTROLLER_SAMPLES].qos))
        deadline = time.monotonic() + _TIMEOUT_S
        while (clock_pub.get_subscription_count() < 1 or block_pub.get_subscription_count() < 1
               or not received):
            rclpy.spin_once(node, timeout_sec=0.05)
            if time.monotonic() > deadline or recorder.poll() is not None:
                print(f'bench_recorder: the recorder did not start: '
                      f'{recorder.stderr.read().decode()[-500:]}', file=sys.stderr)
                return 1
        clock, block = Clock(), _block()
        blocks = count // 100
        start = time.perf_counter()
        for k in range(count):
            if k % 100 == 99:
                publish_with_retry(block_pub, block, CONTROLLER_SAMPLES)
            else:
                clock.clock.nanosec = k
                publish_with_retry(clock_pub, clock, CLOCK)
        while received.get(CLOCK, 0) + received.get(CONTROLLER_SAMPLES, 0) < count:
            rclpy.spin_once(node, timeout_sec=0.01)
            if time.monotonic() > deadline:
                print(f'bench_recorder: recorded {received} of {count}', file=sys.stderr)
                return 1
        elapsed = time.perf_counter() - start
        recorder.send_signal(2)
        recorder.wait(timeout=30)
        node.destroy_node()
        rclpy.try_shutdown()
        if received[CONTROLLER_SAMPLES] != blocks:
            print(f'bench_recorder: {received}', file=sys.stderr)
            return 1
    print(f'recorder_msgs_per_s={count / elapsed:.0f}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
