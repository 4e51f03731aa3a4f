"""Controller node: answers each tilt measurement with a drive command, in lockstep.

Subscribes ``/pos/measurement`` (step k) and ``/pos/reference`` (chunks); publishes
``/pos/command`` for step k, aiming at r((k+1)·Ts), and ``/pos/controller/diagnostics``
(every ``diagnostics_every_steps``). A measurement whose reference has not arrived yet waits
for it. Control law: independent-axis PID (:mod:`pos_controller.pid`); gains in
``config/controller_pid.yaml`` (how they were chosen: ``tools/tune_pid.py``).
Parameters: see ``PARAMETERS``.
"""

from collections import deque

import numpy as np
from pos_common.lockstep import ExperimentMember
from pos_common.node_main import run_node
from pos_common.params import ParamSpec, declare_parameters
from pos_common.publishing import PublisherSet
from pos_common.topics import COMMAND, DIAGNOSTICS, MEASUREMENT, REFERENCE, TOPICS
from pos_controller.pid import PID_TERM_LAYOUT, IndependentPid, PidGains
from pos_controller.reference_buffer import ReferenceBuffer
from pos_pointing_msgs.msg import (ControllerDiagnostics, DriveCommand, ReferenceChunk,
                                   TiltMeasurement)
from rclpy.node import Node

__all__ = ['ControllerNode', 'main', 'PARAMETERS']

CONTROL_LAWS = ('pid',)


def _pid_parameters(axis: str):
    return (
        ParamSpec(f'pid_{axis}.kp_v_per_rad', 0.0, f'PID proportional gain, {axis} [V/rad]',
                  0.0, 1e9),
        ParamSpec(f'pid_{axis}.ki_v_per_rad_s', 2.3e5,
                  f'PID integral gain, {axis} [V/(rad s)]', 0.0, 1e12),
        ParamSpec(f'pid_{axis}.kd_v_s_per_rad', 0.0, f'PID derivative gain, {axis} [V s/rad]',
                  0.0, 1e6),
        ParamSpec(f'pid_{axis}.derivative_filter_s', 2e-4,
                  f'PID derivative low-pass time constant, {axis} [s]', 0.0, 1.0,
                  ),
    )


PARAMETERS = (
    ParamSpec('control_law', 'pid', 'Control law', choices=CONTROL_LAWS),
    ParamSpec('u_limit_v', 5.0, 'Output saturation per axis [V]', 0.1, 10.0),
    *_pid_parameters('x'),
    *_pid_parameters('y'),
    ParamSpec('diagnostics_every_steps', 1,
              'Publish diagnostics every this many steps [steps]', 1, 1_000_000),
    ParamSpec('start_timeout_s', 30.0, 'Wall time allowed for the start handshake [s]',
              0.1, 3600.0),
)


def _gains(values, axis: str) -> PidGains:
    prefix = f'pid_{axis}.'
    return PidGains(values[prefix + 'kp_v_per_rad'], values[prefix + 'ki_v_per_rad_s'],
                    values[prefix + 'kd_v_s_per_rad'], values[prefix + 'derivative_filter_s'])


class ControllerNode(Node):
    """The tilt controller (see module docstring)."""

    def __init__(self):
        super().__init__('controller')
        self.values = declare_parameters(self, PARAMETERS)
        self.gains = (_gains(self.values, 'x'), _gains(self.values, 'y'))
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
        self.law = IndependentPid(*self.gains, signal.step_period_s, self.values['u_limit_v'])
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
        command.source = DriveCommand.SOURCE_PID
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
        diagnostics.source = DriveCommand.SOURCE_PID
        diagnostics.health = ControllerDiagnostics.HEALTH_OK
        diagnostics.reference_x_rad, diagnostics.reference_y_rad = reference
        diagnostics.measured_x_rad, diagnostics.measured_y_rad = (float(m) for m in measured)
        error = np.subtract(reference, measured)
        diagnostics.error_x_rad, diagnostics.error_y_rad = float(error[0]), float(error[1])
        diagnostics.u_x_v, diagnostics.u_y_v = float(u[0]), float(u[1])
        diagnostics.terms = terms.tolist()
        diagnostics.term_layout = PID_TERM_LAYOUT
        self.diagnostics_pub.publish(diagnostics)


def main(args=None):
    return run_node(ControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
