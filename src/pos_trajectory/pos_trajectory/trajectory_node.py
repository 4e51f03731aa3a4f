"""Trajectory node: publishes the reference ahead of the plant in chunks.

On the start signal it publishes ``lookahead_steps`` of reference on ``/pos/reference``
(ReferenceChunk, ``chunk_steps`` samples each), then follows the plant's progress (its RUNNING
statuses on ``/pos/status``) to stay that far ahead, so the controller never waits on it in
steady state. It covers steps 0..total_steps (the controller at the last step k = N−1 aims
at r(N)). Parameters: see ``PARAMETERS``.
"""

import math

import numpy as np
from pos_common.lockstep import ExperimentMember, stamp_from_ns
from pos_common.node_main import run_node
from pos_common.params import ParamSpec, declare_parameters
from pos_common.publishing import PublisherSet
from pos_common.topics import REFERENCE, STATUS, TOPICS
from pos_common.units import URAD
from pos_pointing_msgs.msg import ExperimentStatus, ReferenceChunk
from pos_trajectory.errors import TrajectoryConfigError
from pos_trajectory.shapes import SHAPES, make_shape
from rclpy.node import Node

__all__ = ['TrajectoryNode', 'main', 'PARAMETERS']

PARAMETERS = (
    ParamSpec('shape', 'circle', 'Reference shape', choices=SHAPES),
    ParamSpec('amplitude_urad', 600.0, 'Circle radius / ellipse amplitude R [urad]',
              0.0, 5000.0),
    ParamSpec('frequency_hz', 1.0, 'Circle / ellipse frequency f [Hz]', 1e-3, 1000.0),
    ParamSpec('phase_y_rad', math.pi / 5, 'Ellipse phase of y (Eq. 39: pi/5) [rad]',
              -2 * math.pi, 2 * math.pi),
    ParamSpec('hold_x_urad', 0.0, 'Hold: constant tilt about x [urad]', -5000.0, 5000.0),
    ParamSpec('hold_y_urad', 0.0, 'Hold: constant tilt about y [urad]', -5000.0, 5000.0),
    ParamSpec('chunk_steps', 1000, 'Samples per ReferenceChunk [steps]', 1, 1_000_000),
    ParamSpec('lookahead_steps', 5000, 'How far ahead of the plant to publish [steps]',
              1, 100_000_000),
    ParamSpec('plant_node', '/plant', 'Node whose RUNNING statuses give the progress'),
    ParamSpec('start_timeout_s', 30.0, 'Wall time allowed for the start handshake [s]',
              0.1, 3600.0),
)


class TrajectoryNode(Node):
    """Publishes the reference in chunks, ahead of the plant (see module docstring)."""

    def __init__(self):
        super().__init__('trajectory')
        v = self.values = declare_parameters(self, PARAMETERS)
        try:
            self.shape = make_shape(v['shape'], amplitude_rad=v['amplitude_urad'] * URAD,
                                    frequency_hz=v['frequency_hz'],
                                    phase_y_rad=v['phase_y_rad'],
                                    hold_x_rad=v['hold_x_urad'] * URAD,
                                    hold_y_rad=v['hold_y_urad'] * URAD)
        except TrajectoryConfigError as error:
            raise TrajectoryConfigError(
                f"shape '{v['shape']}' with amplitude_urad = {v['amplitude_urad']:g}, "
                f"hold_x_urad = {v['hold_x_urad']:g}, hold_y_urad = {v['hold_y_urad']:g}: "
                f'{error}') from None
        if v['lookahead_steps'] < v['chunk_steps']:
            v['lookahead_steps'] = v['chunk_steps']
        self.outputs = PublisherSet(self)
        self.reference_pub = self.outputs.add(REFERENCE, ReferenceChunk)
        self.next_step = 0
        self.end_step = 0
        self.create_subscription(ExperimentStatus, STATUS, self._on_status, TOPICS[STATUS].qos)
        self.member = ExperimentMember(self, self.outputs, self._on_start,
                                       start_timeout_s=v['start_timeout_s'])

    def _on_start(self, signal) -> None:
        self.end_step = signal.total_steps + 1
        self._publish_until(self.values['lookahead_steps'])

    def _on_status(self, status: ExperimentStatus) -> None:
        if (self.member.running and status.reporter == self.values['plant_node']
                and status.state == ExperimentStatus.STATE_RUNNING):
            self._publish_until(int(status.step) + self.values['lookahead_steps'])

    def _publish_until(self, step: int) -> None:
        ts = self.member.step_period_s
        chunk = self.values['chunk_steps']
        while self.next_step < min(step, self.end_step):
            steps = np.arange(self.next_step, min(self.next_step + chunk, self.end_step))
            x, y = self.shape.sample(steps * ts)
            message = ReferenceChunk()
            stamp_from_ns(message.header.stamp, round(int(steps[0]) * ts * 1e9))
            message.start_step = int(steps[0])
            message.step_period_s = float(ts)
            message.theta_x_rad = x.tolist()
            message.theta_y_rad = y.tolist()
            message.total_steps = int(self.end_step)
            self.reference_pub.publish(message)
            self.next_step = int(steps[-1]) + 1
            self.member.step = self.next_step
        if self.next_step >= self.end_step:
            self.member.finish()


def main(args=None):
    return run_node(TrajectoryNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
