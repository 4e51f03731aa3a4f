"""Controller node: answers each tilt measurement with a drive command, in lockstep.

Subscribes ``/pos/measurement`` (step k) and ``/pos/reference`` (chunks); publishes
``/pos/command`` for step k, aiming at r((k+1)·Ts), and ``/pos/controller/diagnostics``
(every ``diagnostics_every_steps``). A measurement whose reference has not arrived yet waits
for it. Control laws: MVSTC (:mod:`pos_controller.mvstc`) under its guard with the
independent-axis PID (:mod:`pos_controller.pid`; gains chosen with ``tools/tune_pid.py``) as
bumpless fallback (:mod:`pos_controller.supervisor`), and open loop
(:mod:`pos_controller.open_loop`). Fallbacks, law switches and retunes are published on
``/pos/events``. Parameters marked retunable (``control_law``, ``mvstc.rho``, ``mvstc.mu``,
``mvstc.forgetting``, the PID gains) can be set while running through the standard
parameter services (``ros2 param set``); a bad value is refused with the one-line reason.
Parameters: :mod:`pos_controller.parameters`.
"""

from collections import deque

import numpy as np
from pos_common.errors import ConfigError
from pos_common.lockstep import ExperimentMember
from pos_common.node_main import run_node
from pos_common.param_spec import check_value
from pos_common.params import declare_parameters
from pos_common.publishing import PublisherSet
from pos_common.topics import COMMAND, DIAGNOSTICS, EVENTS, MEASUREMENT, REFERENCE, TOPICS
from pos_controller.laws import make_control_law
from pos_controller.parameters import NODE_NAME, PARAMETERS
from pos_controller.reference_buffer import ReferenceBuffer
from pos_pointing_msgs.msg import (ControllerDiagnostics, DriveCommand, Event, ReferenceChunk,
                                   TiltMeasurement)
from rcl_interfaces.msg import SetParametersResult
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
        self.event_pub = self.outputs.add(EVENTS, Event)
        self._last_stamp = None
        self._last_step = 0
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.create_subscription(TiltMeasurement, MEASUREMENT, self._on_measurement,
                                 TOPICS[MEASUREMENT].qos)
        self.create_subscription(ReferenceChunk, REFERENCE, self._on_reference,
                                 TOPICS[REFERENCE].qos)
        self.member = ExperimentMember(self, self.outputs, self._on_start,
                                       start_timeout_s=self.values['start_timeout_s'])

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        """Validate and apply parameters set while running (SetParameters service)."""
        for parameter in parameters:
            spec = PARAMETERS.by_name.get(parameter.name)
            if spec is None:
                continue
            try:
                check_value(spec, parameter.value)
                if self.law is not None:
                    old = self.values[parameter.name]
                    trial = dict(self.values, **{parameter.name: parameter.value})
                    self.law.retune(trial, [parameter.name])
                    self.values = trial
                    self._event('parameter_change',
                                f'{parameter.name}: {old!r} -> {parameter.value!r}')
                else:
                    self.values[parameter.name] = parameter.value
            except ConfigError as error:
                return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _event(self, code: str, text: str, severity: int = Event.SEVERITY_INFO) -> None:
        event = Event()
        if self._last_stamp is not None:
            event.header.stamp = self._last_stamp
        event.step = self._last_step
        event.source = self.get_fully_qualified_name()
        event.severity = severity
        event.code = code
        event.text = text
        self.event_pub.publish(event)
        self.get_logger().info(f'{code}: {text}')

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
        self._last_stamp, self._last_step = measurement.header.stamp, measurement.step
        u, saturated, terms = self.law.update(reference, measured)
        for code, text in self.law.take_events():
            self._event(code, text, Event.SEVERITY_WARNING if code == 'estimator_fallback'
                        else Event.SEVERITY_INFO)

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
        diagnostics.health = self.law.health
        diagnostics.reference_x_rad, diagnostics.reference_y_rad = reference
        diagnostics.measured_x_rad, diagnostics.measured_y_rad = (float(m) for m in measured)
        error = np.subtract(reference, measured)
        diagnostics.error_x_rad, diagnostics.error_y_rad = float(error[0]), float(error[1])
        diagnostics.u_x_v, diagnostics.u_y_v = float(u[0]), float(u[1])
        diagnostics.terms = terms.tolist()
        diagnostics.term_layout = self.law.term_layout
        estimates = self.law.estimates()
        if estimates is not None:
            diagnostics.parameters = estimates.parameters.tolist()
            diagnostics.parameter_layout = estimates.parameter_layout
            diagnostics.covariance_diagonal = estimates.covariance_diagonal.tolist()
            diagnostics.covariance_trace = estimates.covariance_trace
            diagnostics.prediction_error_x_rad, diagnostics.prediction_error_y_rad = (
                float(e) for e in estimates.prediction_error_rad)
        self.diagnostics_pub.publish(diagnostics)


def main(args=None):
    return run_node(ControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
