"""Sample blocks back into per-step messages, for a replay (``expand_samples``).

The inverse of what the plant and controller nodes record: a PlantSamples block becomes the
PlantTruth and TiltMeasurement of each of its steps, a ControllerSamples block the
DriveCommand of each step and the ControllerDiagnostics of each diagnostics step, with the
same values and stamps, in step order.
"""

from typing import Iterator, Tuple

from pos_common.sim_time import stamp_from_ns, step_time_ns
from pos_common.topics import COMMAND, DIAGNOSTICS, MEASUREMENT, TRUTH

from pos_pointing_msgs.msg import (ControllerDiagnostics, ControllerSamples, DriveCommand,
                                   PlantSamples, PlantTruth, TiltMeasurement)

__all__ = ['expand_plant_samples', 'expand_controller_samples']


def _stamp(message, step: int, sample_period_s: float) -> None:
    stamp_from_ns(message.header.stamp, step_time_ns(step, sample_period_s))


def expand_plant_samples(block: PlantSamples) -> Iterator[Tuple[str, object]]:
    """(topic, message) of every step of ``block``: PlantTruth, then TiltMeasurement."""
    size = block.hysteresis_size
    for i in range(len(block.theta_x_rad)):
        step = block.start_step + i
        truth = PlantTruth()
        _stamp(truth, step, block.step_period_s)
        truth.step = step
        truth.theta_x_rad, truth.theta_y_rad = block.theta_x_rad[i], block.theta_y_rad[i]
        truth.omega_x_rad_s, truth.omega_y_rad_s = block.omega_x_rad_s[i], block.omega_y_rad_s[i]
        truth.u_applied_x_v, truth.u_applied_y_v = (block.u_applied_x_v[i],
                                                    block.u_applied_y_v[i])
        truth.stack_voltage_v = block.stack_voltage_v[4 * i:4 * i + 4]
        truth.hysteresis_state = block.hysteresis_state[size * i:size * (i + 1)]
        truth.hysteresis_layout = block.hysteresis_layout
        truth.antenna_loaded = bool(block.antenna_loaded[i])
        truth.disturbance_x_rad = block.disturbance_x_rad[i]
        truth.disturbance_y_rad = block.disturbance_y_rad[i]
        yield TRUTH, truth
        measurement = TiltMeasurement()
        measurement.header.stamp = truth.header.stamp
        measurement.run_token = block.run_token
        measurement.step = step
        measurement.theta_x_rad = block.measured_x_rad[i]
        measurement.theta_y_rad = block.measured_y_rad[i]
        yield MEASUREMENT, measurement


def expand_controller_samples(block: ControllerSamples) -> Iterator[Tuple[str, object]]:
    """(topic, message) of every step of ``block``: its DriveCommand, then (at a
    diagnostics step) its ControllerDiagnostics."""
    diagnostics = {int(step): index for index, step in enumerate(block.diagnostics_step)}
    terms, parameters, variances = (block.term_count, block.parameter_count,
                                    block.variance_count)
    for i in range(len(block.u_x_v)):
        step = block.start_step + i
        command = DriveCommand()
        _stamp(command, step, block.step_period_s)
        command.run_token = block.run_token
        command.step = step
        command.u_x_v, command.u_y_v = block.u_x_v[i], block.u_y_v[i]
        command.saturated_x = bool(block.saturated_x[i])
        command.saturated_y = bool(block.saturated_y[i])
        command.source = block.source[i]
        yield COMMAND, command
        j = diagnostics.get(step)
        if j is None:
            continue
        loop = ControllerDiagnostics()
        loop.header.stamp = command.header.stamp
        loop.step = step
        loop.source = command.source
        loop.health = block.health[j]
        loop.reference_x_rad, loop.reference_y_rad = (block.reference_x_rad[j],
                                                      block.reference_y_rad[j])
        loop.measured_x_rad, loop.measured_y_rad = (block.measured_x_rad[j],
                                                    block.measured_y_rad[j])
        loop.error_x_rad = loop.reference_x_rad - loop.measured_x_rad
        loop.error_y_rad = loop.reference_y_rad - loop.measured_y_rad
        loop.u_x_v, loop.u_y_v = command.u_x_v, command.u_y_v
        loop.terms = block.terms[terms * j:terms * (j + 1)]
        loop.term_layout = block.term_layout
        if parameters:
            loop.parameters = block.parameters[parameters * j:parameters * (j + 1)]
            loop.covariance_diagonal = block.covariance_diagonal[variances * j:
                                                                 variances * (j + 1)]
            loop.parameter_layout = block.parameter_layout
            loop.covariance_trace = block.covariance_trace[j]
            loop.prediction_error_x_rad = block.prediction_error_x_rad[j]
            loop.prediction_error_y_rad = block.prediction_error_y_rad[j]
        yield DIAGNOSTICS, loop
