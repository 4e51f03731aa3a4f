"""Controller node: answers each tilt measurement with a drive command, in lockstep.

Subscribes ``/pos/measurement`` (step k) and ``/pos/reference`` (chunks); publishes
``/pos/command`` for step k, aiming at r((k+1)·Ts) — one message each way per step, the
critical path, read raw and sent pre-serialized (:mod:`pos_common.lockstep_codec`). For the
recording it keeps every command and, every ``diagnostics_every_steps`` steps, the loop
state (the law's terms, MVSTC's estimates and covariance), and publishes them in blocks of
``chunk_steps`` steps on ``/pos/controller/samples`` (ControllerSamples). A measurement
whose reference has not arrived yet waits for it; measurements and chunks that arrive
before the start signal are kept for it, checked and bounded
(:class:`pos_common.lockstep.EarlyInputs`). The law is the one the parameters describe
(:mod:`pos_controller.laws`); fallbacks, law switches and retunes are events on
``/pos/events``. Retunable parameters can be set while running (``ros2 param set``); a bad
value, or any change once the run is over, is refused with a one-line reason; one refused
while running is also a refused input in the record (``input_rejected``, kind
``parameter_set``). Parameters: :mod:`pos_controller.parameters`.

Every command passes the safety step (:mod:`pos_controller.safety`) after the law, in the
law's one compiled call per step (:func:`~pos_controller.safety.law_and_safety`), as in
the ROS-free loop (the same numbers bit for bit): once it trips, a ``safety_stop`` event
(WARNING) names the cause and the node answers with the shaped ramp to 0 V; once the ramp is
done, a ``safety_ramp_done`` event, and the node answers 0 V until the run's end.
"""

import math
from collections import deque

import numpy as np

from pos_common.errors import ConfigError
from pos_common.events import EventReporter, Rejections
from pos_common.live_changes import (PARAMETER_CHANGE, REFUSED_SET, change_text,
                                     checked_schedule, refusal_text, spec_refusals)
from pos_common.lockstep import (MAX_EARLY_INPUTS, EarlyInputs, ExperimentMember,
                                  expected_run_token)
from pos_common.lockstep_codec import Measurement, decode_measurement, encode_command
from pos_common.message_constants import SEVERITY_INFO, SEVERITY_WARNING
from pos_common.node_main import run_node
from pos_common.param_spec import check_value
from pos_common.params import NODE_OPTIONS, declare_parameters
from pos_common.publishing import PublisherSet
from pos_common.samples import COMMAND_COLUMNS, DIAGNOSTIC_HEAD, SampleBlock
from pos_common.topics import COMMAND, CONTROLLER_SAMPLES, MEASUREMENT, REFERENCE, subscribe
from pos_common.sample_messages import controller_samples_message
from pos_controller.law import WARNING_EVENTS, outliers_text
from pos_controller.laws import make_control_law
from pos_controller.open_loop import OpenLoop
from pos_controller.parameters import NODE_NAME, PARAMETERS
from pos_controller.reference_buffer import ReferenceBuffer, chunk_problem
from pos_controller.safety import law_and_safety, safety_state_from_values, safety_trip
from pos_pointing_msgs.msg import ControllerSamples, DriveCommand, ReferenceChunk, TiltMeasurement
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

__all__ = ['ControllerNode', 'main']


_VALIDATION_PERIOD_S = 1e-4
"""Ts the law is first built at, to check the parameters before the run (the suite's Ts:
the law built then is the one the run uses, unless its start signal gives another)."""


class ControllerNode(Node):
    """The tilt controller (see module docstring)."""

    def __init__(self):
        super().__init__(NODE_NAME, **NODE_OPTIONS)
        self.values = declare_parameters(self, PARAMETERS)
        # Fails on a bad combination before the run; kept for the start (building fits the
        # MVSTC initial models).
        self._built_law = (_VALIDATION_PERIOD_S, dict(self.values),
                           make_control_law(self.values, _VALIDATION_PERIOD_S))
        self._schedule = deque(checked_schedule(self.values['retune_schedule'], PARAMETERS))
        self.law = None
        self.safety = None
        self._applied = np.empty(2)
        self._ramp_reported = False
        self.total_steps = 0
        self.step_period_s = 0.0
        self.references = ReferenceBuffer()
        self.pending = deque()
        self.commands = self.diagnostics = None
        self._estimate_columns = None
        self.outputs = PublisherSet(self)
        self.command_pub = self.outputs.add(COMMAND, DriveCommand)
        self.samples_pub = self.outputs.add(CONTROLLER_SAMPLES, ControllerSamples)
        self.events = EventReporter(self, self.outputs)
        self.rejections = Rejections(self.events)
        self.run_token = 0
        self._last_step = 0
        self._next_step = 0          # the measurement's step the lockstep expects next
        self._last_command = None    # the last command sent (bytes), repeated on request
        token = expected_run_token()
        self._early_chunks = EarlyInputs(self.rejections, token, 'a reference chunk',
                                         'reference_token', 'early_reference',
                                         MAX_EARLY_INPUTS)
        self._early_measurements = EarlyInputs(self.rejections, token, 'a measurement',
                                               'token', 'early_measurement',
                                               MAX_EARLY_INPUTS)
        self._outliers_reported = 0
        self.add_pre_set_parameters_callback(self._record_spec_refusals)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        subscribe(self, MEASUREMENT, TiltMeasurement, self._on_measurement, raw=True)
        subscribe(self, REFERENCE, ReferenceChunk, self._on_reference)
        self.member = ExperimentMember(self, self.outputs, self._on_start,
                                       start_timeout_s=self.values['start_timeout_s'])

    def _record_refusal(self, name: str, value, reason: str) -> None:
        """A live set refused while running, as a refused input at the step it would have
        applied from (a refusal before the start or after the end changes no step)."""
        if self.law is not None and self.member.running:
            self.rejections.reject(self._next_step, REFUSED_SET,
                                   refusal_text(name, value, reason))

    def _record_spec_refusals(self, parameters):
        """rclpy's pre-set callback: record each value its spec refuses (rclpy's range check,
        which runs next, refuses it before :meth:`_on_set_parameters` sees it); the
        parameters go on unchanged."""
        for name, value, reason in spec_refusals(parameters, PARAMETERS):
            self._record_refusal(name, value, reason)
        return parameters

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        """Validate and apply parameters set while running. The request is checked whole
        before the law changes, so the law always equals the parameter server: rclpy calls
        this once per parameter for SetParameters (ROS's per-parameter semantics) and once
        for all of them for SetParametersAtomically (all or nothing). A value equal to the
        current one changes nothing and records nothing. An accepted change applies from
        the next step answered and is recorded at that step (:mod:`pos_common.live_changes`),
        so rerun repeats it."""
        changes = {parameter.name: parameter.value for parameter in parameters
                   if parameter.name in PARAMETERS.by_name
                   and parameter.value != self.values[parameter.name]}
        if changes and self.law is not None and not self.member.running:
            # Finished (or failed): no step is left for a change to apply from.
            return SetParametersResult(successful=False, reason=(
                f'the run is over (it ended at step {self.member.step}): a change would '
                'apply to no step'))
        try:
            for name, value in changes.items():
                check_value(PARAMETERS[name], value)     # recorded by the pre-set callback
        except ConfigError as error:
            return SetParametersResult(successful=False, reason=str(error))
        trial = dict(self.values, **changes)
        try:
            if self.law is not None and changes:
                self.law.retune(trial, list(changes))
        except ConfigError as error:
            for name, value in changes.items():
                self._record_refusal(name, value, str(error))
            return SetParametersResult(successful=False, reason=str(error))
        if self.law is not None:
            for name, value in changes.items():
                self.events.report(self._next_step, PARAMETER_CHANGE,
                                   change_text(name, self.values[name], value))
        self.values = trial
        return SetParametersResult(successful=True)

    def _apply_scheduled(self, step: int) -> None:
        """The ``retune_schedule`` entries due at ``step``, in their order, as live requests
        (each through :meth:`_on_set_parameters`)."""
        due = []
        while self._schedule and self._schedule[0][0] <= step:
            due.append(self._schedule.popleft())
        # A refused entry is recorded as any refused live set is, by the callbacks.
        self.set_parameters([Parameter(name, value=value) for _, name, value in due])

    def _on_start(self, signal) -> None:
        period, values, law = self._built_law
        self._built_law = None
        if period != signal.step_period_s or values != self.values:
            law = make_control_law(self.values, signal.step_period_s)  # another Ts, retuned
        self.law = law
        self.safety = safety_state_from_values(self.values, signal.step_period_s,
                                               closed_loop=not isinstance(law, OpenLoop))
        self.total_steps = signal.total_steps
        self.step_period_s = signal.step_period_s
        self.run_token = self.events.run_token = signal.run_token
        self.events.step_period_s = signal.step_period_s
        chunk, every = self.values['chunk_steps'], self.values['diagnostics_every_steps']
        estimates = self.law.estimates()
        parameters = 0 if estimates is None else len(estimates.parameters)
        variances = 0 if estimates is None else len(estimates.covariance_diagonal)
        self.commands = SampleBlock(COMMAND_COLUMNS, chunk)
        self.diagnostics = SampleBlock(
            DIAGNOSTIC_HEAD + (
             ('terms', len(self.law.term_layout.split(','))), ('parameters', parameters),
             ('covariance_diagonal', variances), ('covariance_trace', 1),
             ('prediction_error', 2)), -(-chunk // every) + 1)
        columns = self.diagnostics.slices
        # The estimates' columns, contiguous in write_estimates' order (laws with an
        # estimator only): one call fills them every recorded step.
        self._estimate_columns = None if estimates is None else slice(
            columns['parameters'].start, columns['prediction_error'].stop)
        for reference_chunk in self._early_chunks.take():
            self._on_reference(reference_chunk)
        # Checked by _drain now that the token is known (a node started by hand kept all).
        self.pending.extend(self._early_measurements.take())
        self._drain()

    def _on_reference(self, chunk: ReferenceChunk) -> None:
        if self.law is not None and not self.member.running:
            return
        if self.law is None:
            self._early_chunks.keep(chunk, chunk.run_token)
            return
        if chunk.run_token != self.run_token:
            self.rejections.reject(self._last_step, 'reference_token', 'a reference chunk with '
                                   f'run token {chunk.run_token} (this run: {self.run_token})')
            return
        x, y = np.asarray(chunk.theta_x_rad, float), np.asarray(chunk.theta_y_rad, float)
        problem = chunk_problem(x, y)
        if problem is not None:
            self.rejections.reject(self._last_step, 'reference', f'the reference chunk at '
                                   f'step {chunk.start_step}: {problem}')
            return
        self.references.add(chunk.start_step, x, y)
        self._drain()

    def _on_measurement(self, data: bytes) -> None:
        if self.law is not None and not self.member.running:
            return                       # finished: the run's numbers and counts are closed
        measurement = decode_measurement(data)
        if measurement is None:
            self.rejections.reject(self._next_step, 'malformed', 'a /pos/measurement message '
                                   'that is not a TiltMeasurement')
            return
        if self.law is None:
            self._early_measurements.keep(measurement, measurement.run_token)
            return
        self.pending.append(measurement)
        self._drain()

    def _drain(self) -> None:
        """Answer every queued measurement whose reference r(k+1) is known.

        Strays are refused before the law sees them (checked here, in order: a node started
        by hand knows the run's token only from the start signal on): the run's token, and
        exactly the next step — a duplicate would be learned twice, a stale one would block
        the queue."""
        while self.pending and self.law is not None:
            measurement = self.pending[0]
            if measurement.run_token != self.run_token:
                self.pending.popleft()
                self.rejections.reject(self._next_step, 'token', f'a measurement with run '
                                       f'token {measurement.run_token} (this run: '
                                       f'{self.run_token})')
                continue
            if measurement.step == self._next_step - 1 and self._last_command is not None:
                # The plant repeats a measurement it got no answer to: repeat the answer
                # (the law has learned from it once).
                self.pending.popleft()
                self.command_pub.publish(self._last_command)
                continue
            if measurement.step != self._next_step:
                self.pending.popleft()
                self.rejections.reject(self._next_step, 'step', f'a measurement for step '
                                       f'{measurement.step} while expecting step '
                                       f'{self._next_step}')
                continue
            reference = self.references.get(measurement.step + 1)
            if reference is None:
                return
            self.pending.popleft()
            if self._schedule:
                self._apply_scheduled(measurement.step)
            self._next_step = measurement.step + 1
            self._answer(measurement, reference)

    def _answer(self, measurement: Measurement, reference) -> None:
        step = measurement.step
        measured = (measurement.theta_x_rad, measurement.theta_y_rad)
        self._last_step = step
        if not (math.isfinite(measured[0]) and math.isfinite(measured[1])):
            # Counted here; the law itself ignores the sample and holds its last input
            # (pos_controller.law.SampleDefence): neither the estimator nor the PID sees it.
            self.rejections.reject(step, 'non_finite', f'the measurement of step {step} is '
                                   f'({measured[0]!r}, {measured[1]!r}) rad: ignored')
        (_, saturated, terms), tripped = law_and_safety(self.law, reference, measured,
                                                        self.safety, self._applied)
        for code, text in self.law.take_events():
            self.events.report(step, code, text, SEVERITY_WARNING
                               if code in WARNING_EVENTS else SEVERITY_INFO)
        u = self._safety_events(step, tripped)
        if step == self.values['fault_injection.nan_command_step']:
            u = np.full(2, math.nan)
            self.events.report(step, 'fault_injected', f'the command of step {step} is sent '
                               'as NaN (fault_injection.nan_command_step)', SEVERITY_WARNING)
        self._last_command = encode_command(
            measurement.sec, measurement.nanosec, self.run_token, step, float(u[0]),
            float(u[1]), bool(saturated[0]), bool(saturated[1]), self.law.source)
        self.command_pub.publish(self._last_command)
        self._record(step, reference, measured, u, saturated, terms)
        self.member.step = step + 1
        if self.member.step >= self.total_steps:
            self._publish_samples()
            self.rejections.report_totals(self.member.step)
            self.member.finish()

    def _safety_events(self, step: int, tripped: bool):
        """The safety step's events of this step; the drive it gave (the law's until it
        trips)."""
        if tripped:
            trip = safety_trip(self.safety, self.step_period_s)
            self.events.report(step, 'safety_stop', f'safety stop: {trip.line()}; the drive '
                               'ramps to 0 V', SEVERITY_WARNING)
        if self.safety.status[0]['done'] and not self._ramp_reported:
            self._ramp_reported = True
            self.events.report(step, 'safety_ramp_done', f'the drive is at 0 V from step '
                               f'{step} on (safety stop at step '
                               f'{int(self.safety.status[0]["trip_step"])})', SEVERITY_WARNING)
        return self._applied.copy()

    def _record(self, step, reference, measured, u, saturated, terms) -> None:
        row, columns = self.commands.row(step), self.commands.slices
        row[columns['u']] = u
        row[columns['saturated']] = saturated
        row[columns['source']] = self.law.source
        if step % self.values['diagnostics_every_steps'] == 0:
            row, columns = self.diagnostics.row(step), self.diagnostics.slices
            row[columns['health']] = self.law.health
            row[columns['reference']] = reference
            row[columns['measured']] = measured
            row[columns['terms']] = terms
            if self._estimate_columns is not None:
                self.law.estimates_into(row[self._estimate_columns])
            if step == self.values['fault_injection.nan_diagnostic_step']:
                row[1:] = math.nan           # everything but the health
        if self.commands.full:
            self._publish_samples()

    def _publish_samples(self) -> None:
        commands, diagnostics = self.commands, self.diagnostics
        if commands.count == 0:
            return
        estimates = self.law.estimates()
        message = controller_samples_message(
            commands.values[:commands.count], diagnostics.steps[:diagnostics.count],
            diagnostics.values[:diagnostics.count], commands.start_step, self.step_period_s,
            self.run_token, self.law.term_layout, estimates)
        outliers = 0 if estimates is None else estimates.outliers_ignored
        if outliers > self._outliers_reported:
            self._outliers_reported = outliers
            self.events.report(self._last_step, 'estimator_outliers', outliers_text(outliers),
                               SEVERITY_WARNING)
        self.rejections.fill(message, estimator_outlier=outliers)
        self.samples_pub.publish(message)
        commands.clear()
        diagnostics.clear()


def main(args=None):
    return run_node(ControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
