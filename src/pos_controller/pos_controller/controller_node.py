"""Controller node: answers each tilt measurement with a drive command, in lockstep.

Subscribes ``/pos/measurement`` (step k) and ``/pos/reference`` (chunks); publishes
``/pos/command`` for step k, aiming at r((k+1)·Ts), and ``/pos/controller/diagnostics``
(every ``diagnostics_every_steps``). A measurement whose reference has not arrived yet waits
for it. Control laws: independent-axis PID (:mod:`pos_controller.pid`; gains in
``config/controller_pid.yaml``, chosen with ``tools/tune_pid.py``) and open loop
(:mod:`pos_controller.open_loop`). Parameters: :mod:`pos_controller.parameters`.
"""

from collections import deque

import numpy as np
from pos_common.lockstep import ExperimentMember
from pos_common.node_main import run_node
from pos_common.params import declare_parameters
from pos_common.publishing import PublisherSet
from pos_common.topics import COMMAND, DIAGNOSTICS, MEASUREMENT, REFERENCE, TOPICS
from pos_controller.parameters import NODE_NAME, PARAMETERS, make_control_law
from pos_controller.reference_buffer import ReferenceBuffer
from pos_pointing_msgs.msg import (ControllerDiagnostics, DriveCommand, ReferenceChunk,
                                   TiltMeasurement)
from rclpy.node import Node

__all__ = ['ControllerNode', 'main']

class ControllerNode(Node):
    """The tilt controller (see module docstring)."""

    def __init__(self):
        super().__init__(NODE_NAME)
        self.values = declare_parameters(self, PARAMETERS)
        make_control_law(self.values, 1e-4)  # fail on a bad combination before the run
        self.law = None
        self.total_steps = 0
        self.references = ReferenceBuffer()
        self.pending = deque()
        self.outputs = PublisherSet(self)
        self.command_pub = self.outputs.add(COMMAND, DriveCommand)
        self.diagnostics_pub = self.outputs.add(DIAGNOSTICS, ControllerDiagnostics)
        self.create_subscription(TiltMeasurement, MEASUREMENT, self._on_measurement,
                                 TOPICS[MEASUREMENT].qos)
        self.create_subscription(ReferenceChunk, REFERENCE, self._on_reference,
                                 TOPICS[REFERENCE].qos)
        self.member = ExperimentMember(self, self.outputs, self._on_start,
                                       start_timeout_s=self.values['start_timeout_s'])

    def _on_start(self, signal) -> None:
        self.law = make_control_law(self.values, signal.step_period_s)
        self.total_steps = signal.total_steps
        self._drain()

    def _on_reference(self, chunk: ReferenceChunk) -> None:
        self.references.add(chunk.start_step, chunk.theta_x_rad, chunk.theta_y_rad)
        self._drain()

    def _on_measurement(self, measurement: TiltMeasurement) -> None:
        self.pending.append(measurement)
        self._drain()

    def _drain(self) -> None:
        """Answer every queued measurement whose reference r(k+1) is known."""
        while self.pending and self.law is not None:
            measurement = self.pending[0]
            reference = self.references.get(measurement.step + 1)
            if reference is None:
                return
            self.pending.popleft()
            self._answer(measurement, reference)

    def _answer(self, measurement: TiltMeasurement, reference) -> None:
        measured = (measurement.theta_x_rad, measurement.theta_y_rad)
        u, saturated, terms = self.law.update(reference, measured)

        command = DriveCommand()
        command.header.stamp = measurement.header.stamp
        command.step = measurement.step
        command.u_x_v, command.u_y_v = float(u[0]), float(u[1])
        command.saturated_x, command.saturated_y = bool(saturated[0]), bool(saturated[1])
        command.source = self.law.source
        self.command_pub.publish(command)

        if measurement.step % self.values['diagnostics_every_steps'] == 0:
            self._publish_diagnostics(measurement, reference, measured, u, terms)
        self.member.step = measurement.step + 1
        if self.member.step >= self.total_steps:
            self.member.finish()

    def _publish_diagnostics(self, measurement, reference, measured, u, terms) -> None:
        diagnostics = ControllerDiagnostics()
        diagnostics.header.stamp = measurement.header.stamp
        diagnostics.step = measurement.step
        diagnostics.source = self.law.source
        diagnostics.health = ControllerDiagnostics.HEALTH_OK
        diagnostics.reference_x_rad, diagnostics.reference_y_rad = reference
        diagnostics.measured_x_rad, diagnostics.measured_y_rad = (float(m) for m in measured)
        error = np.subtract(reference, measured)
        diagnostics.error_x_rad, diagnostics.error_y_rad = float(error[0]), float(error[1])
        diagnostics.u_x_v, diagnostics.u_y_v = float(u[0]), float(u[1])
        diagnostics.terms = terms.tolist()
        diagnostics.term_layout = self.law.term_layout
        self.diagnostics_pub.publish(diagnostics)


def main(args=None):
    return run_node(ControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
