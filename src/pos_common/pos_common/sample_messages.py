"""The recording's sample blocks as messages, built in one place from rows of steps.

The plant node and the loop node record the same per-step rows (the plant's outputs in
:data:`pos_plant_sim.kernels.RECORDED_OUTPUTS` order, then the hysteresis state; the
controller's drive, flags and every N-th step's diagnostics) and turn a block of them into
``PlantSamples`` / ``ControllerSamples`` here, so both recordings are the same message by
construction.
"""

from pos_common.samples import float64_array
from pos_common.sim_time import stamp_from_ns, step_time_ns
from pos_pointing_msgs.msg import PlantSamples

__all__ = ['plant_samples_message']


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
