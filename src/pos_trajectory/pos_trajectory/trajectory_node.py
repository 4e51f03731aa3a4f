"""Trajectory node: publishes the reference ahead of the plant in chunks.

On the start signal it publishes ``lookahead_steps`` of reference on ``/pos/reference``
(ReferenceChunk, ``chunk_steps`` samples each), then follows the plant's progress (its RUNNING
statuses on ``/pos/status``) to stay that far ahead, so the controller never waits on it in
steady state. It covers steps 0..total_steps (the controller at the last step k = N−1 aims
at r(N)). Shapes: :mod:`pos_trajectory.shapes`; parameters:
:mod:`pos_trajectory.parameters`.
"""

import numpy as np
from pos_common.lockstep import ExperimentMember
from pos_common.node_main import run_node
from pos_common.params import NODE_OPTIONS, declare_parameters
from pos_common.publishing import PublisherSet
from pos_common.sim_time import stamp_from_ns, step_time_ns
from pos_common.topics import REFERENCE, STATUS, subscribe
from pos_pointing_msgs.msg import ExperimentStatus, ReferenceChunk
from pos_trajectory.parameters import NODE_NAME, PARAMETERS, shape_from_parameters
from rclpy.node import Node

__all__ = ['TrajectoryNode', 'main']

class TrajectoryNode(Node):
    """Publishes the reference in chunks, ahead of the plant (see module docstring)."""

    def __init__(self):
        super().__init__(NODE_NAME, **NODE_OPTIONS)
        v = self.values = declare_parameters(self, PARAMETERS)
        self.shape = shape_from_parameters(v)
        if v['lookahead_steps'] < v['chunk_steps']:
            v['lookahead_steps'] = v['chunk_steps']
        self.outputs = PublisherSet(self)
        self.reference_pub = self.outputs.add(REFERENCE, ReferenceChunk)
        self.next_step = 0
        self.end_step = 0
        plant = v['plant_node']
        self.plant_name = plant if plant.startswith('/') else \
            self.get_namespace().rstrip('/') + '/' + plant
        subscribe(self, STATUS, ExperimentStatus, self._on_status)
        self.member = ExperimentMember(self, self.outputs, self._on_start,
                                       start_timeout_s=v['start_timeout_s'])

    def _on_start(self, signal) -> None:
        self.end_step = signal.total_steps + 1
        self._publish_until(self.values['lookahead_steps'])

    def _on_status(self, status: ExperimentStatus) -> None:
        if (self.member.running and status.reporter == self.plant_name
                and status.state == ExperimentStatus.STATE_RUNNING
                and status.run_token == self.member.signal.run_token):
            self._publish_until(int(status.step) + self.values['lookahead_steps'])

    def _publish_until(self, step: int) -> None:
        ts = self.member.step_period_s
        chunk = self.values['chunk_steps']
        while self.next_step < min(step, self.end_step):
            steps = np.arange(self.next_step, min(self.next_step + chunk, self.end_step))
            x, y = self.shape.sample(steps * ts)
            message = ReferenceChunk()
            stamp_from_ns(message.header.stamp, step_time_ns(int(steps[0]), ts))
            message.run_token = self.member.signal.run_token
            message.start_step = int(steps[0])
            message.step_period_s = float(ts)
            message.theta_x_rad = x.tolist()
            message.theta_y_rad = y.tolist()
            self.reference_pub.publish(message)
            self.next_step = int(steps[-1]) + 1
            self.member.step = self.next_step
        if self.next_step >= self.end_step:
            self.member.finish()


def main(args=None):
    return run_node(TrajectoryNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
