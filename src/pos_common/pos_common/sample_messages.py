"""The recording's sample blocks as messages, built in one place from rows of steps.

The plant node and the loop node record the same per-step rows (the plant's outputs in
:data:`pos_plant_sim.kernels.RECORDED_OUTPUTS` order, then the hysteresis state; the
controller's drive, flags and every N-th step's diagnostics) and turn a block of them into
``PlantSamples`` / ``ControllerSamples`` here, so both recordings are the same message by
construction.
"""

import numpy as np

from pos_common.samples import float64_array, uint8_array
from pos_common.sim_time import stamp_from_ns, step_time_ns
from pos_pointing_msgs.msg import ControllerSamples, PlantSamples

__all__ = ['plant_samples_message', 'controller_samples_message']


def plant_samples_message(rows, slices, start_step: int, step_period_s: float,
                          run_token: int, hysteresis_layout: str,
                          sensor_layout: str) -> PlantSamples:
    """The PlantSamples block of ``rows`` (steps × columns:
    :data:`pos_plant_sim.kernels.RECORDED_OUTPUTS` then the hysteresis state, at ``slices``
    by name) from ``start_step`` on; the rejection counts and the deadline fields are the
    caller's."""
    message = PlantSamples()
    stamp_from_ns(message.header.stamp, step_time_ns(start_step, step_period_s))
    message.run_token = run_token
    message.start_step = start_step
    message.step_period_s = step_period_s
    for field, column, index in (
            ('theta_x_rad', 'theta', 0), ('theta_y_rad', 'theta', 1),
            ('omega_x_rad_s', 'omega', 0), ('omega_y_rad_s', 'omega', 1),
            ('u_applied_x_v', 'u_applied', 0), ('u_applied_y_v', 'u_applied', 1),
            ('disturbance_x_rad', 'disturbance', 0), ('disturbance_y_rad', 'disturbance', 1),
            ('measured_x_rad', 'measured', 0), ('measured_y_rad', 'measured', 1)):
        setattr(message, field, float64_array(rows[:, slices[column].start + index]))
    message.stack_voltage_v = float64_array(rows[:, slices['stack_voltage']].ravel())
    hysteresis = rows[:, slices['readings'].stop:]
    message.hysteresis_state = float64_array(hysteresis.ravel())
    message.hysteresis_size = hysteresis.shape[1]
    message.hysteresis_layout = hysteresis_layout
    message.antenna_loaded = (rows[:, slices['loaded'].start] != 0).tolist()
    message.sensor_displacement_m = float64_array(rows[:, slices['readings']].ravel())
    message.sensor_layout = sensor_layout
    return message


def controller_samples_message(commands, diagnostic_steps, diagnostics, start_step: int,
                               step_period_s: float, run_token: int, term_layout: str,
                               estimates) -> ControllerSamples:
    """The ControllerSamples block of ``commands`` (steps ×
    :data:`pos_common.samples.COMMAND_COLUMNS`) from ``start_step`` on and of
    ``diagnostics`` (one row per step of ``diagnostic_steps``:
    :data:`pos_common.samples.DIAGNOSTIC_HEAD`, the T terms of ``term_layout``, then, for a law with
    ``estimates`` (its :class:`~pos_controller.law.Estimates`, or None), its P parameters,
    V variances, the covariance trace and the prediction error (2) [rad]). Without
    estimates the trace and the prediction error are zeros, as the controller node has
    always recorded them. The rejection counts are the caller's."""
    message = ControllerSamples()
    stamp_from_ns(message.header.stamp, step_time_ns(start_step, step_period_s))
    message.run_token = run_token
    message.start_step = start_step
    message.step_period_s = step_period_s
    message.u_x_v = float64_array(commands[:, 0])
    message.u_y_v = float64_array(commands[:, 1])
    message.saturated_x = (commands[:, 2] != 0).tolist()
    message.saturated_y = (commands[:, 3] != 0).tolist()
    message.source = uint8_array(commands[:, 4])
    message.diagnostics_step = [int(step) for step in diagnostic_steps]
    message.health = uint8_array(diagnostics[:, 0])
    message.reference_x_rad = float64_array(diagnostics[:, 1])
    message.reference_y_rad = float64_array(diagnostics[:, 2])
    message.measured_x_rad = float64_array(diagnostics[:, 3])
    message.measured_y_rad = float64_array(diagnostics[:, 4])
    terms = len(term_layout.split(','))
    at = 5 + terms
    message.terms = float64_array(diagnostics[:, 5:at].ravel())
    message.term_count = terms
    message.term_layout = term_layout
    if estimates is None:
        trace, prediction_error = np.zeros(len(diagnostics)), np.zeros((len(diagnostics), 2))
    else:
        parameters, variances = len(estimates.parameters), len(estimates.covariance_diagonal)
        message.parameters = float64_array(diagnostics[:, at:at + parameters].ravel())
        at += parameters
        message.covariance_diagonal = float64_array(diagnostics[:, at:at + variances].ravel())
        at += variances
        trace, prediction_error = diagnostics[:, at], diagnostics[:, at + 1:at + 3]
        message.parameter_count = parameters
        message.variance_count = variances
        message.parameter_layout = estimates.parameter_layout
    message.covariance_trace = float64_array(trace)
    message.prediction_error_x_rad = float64_array(prediction_error[:, 0])
    message.prediction_error_y_rad = float64_array(prediction_error[:, 1])
    return message
