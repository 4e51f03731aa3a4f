"""The controller node's parameters (ROS-free) and the control law they describe.

``PARAMETERS`` is what ``controller_node`` declares; :func:`make_control_law` builds the
law for a run. Each law object has ``update(reference, measured) → (u, saturated, terms)``,
``source`` (the DriveCommand SOURCE_* value) and ``term_layout``.
"""

from typing import Any, Dict

from pos_common.param_spec import ParamSpec
from pos_controller.open_loop import DEFAULT_GAINS_V_PER_RAD, OpenLoop
from pos_controller.pid import IndependentPid, PidGains

__all__ = ['PARAMETERS', 'CONTROL_LAWS', 'make_control_law', 'NODE_NAME']

NODE_NAME = 'controller'
CONTROL_LAWS = ('pid', 'open_loop')


def _pid_parameters(axis: str):
    return (
        ParamSpec(f'pid_{axis}.kp_v_per_rad', 0.0, f'PID proportional gain, {axis} [V/rad]',
                  0.0, 1e9),
        ParamSpec(f'pid_{axis}.ki_v_per_rad_s', 2.3e5,
                  f'PID integral gain, {axis} [V/(rad s)]', 0.0, 1e12),
        ParamSpec(f'pid_{axis}.kd_v_s_per_rad', 0.0, f'PID derivative gain, {axis} [V s/rad]',
                  0.0, 1e6),
        ParamSpec(f'pid_{axis}.derivative_filter_s', 2e-4,
                  f'PID derivative low-pass time constant, {axis} [s]', 0.0, 1.0),
    )


PARAMETERS = (
    ParamSpec('control_law', 'pid', 'Control law', choices=CONTROL_LAWS),
    ParamSpec('u_limit_v', 5.0, 'Output saturation per axis [V]', 0.1, 10.0),
    *_pid_parameters('x'),
    *_pid_parameters('y'),
    ParamSpec('open_loop.gain_x_v_per_rad', DEFAULT_GAINS_V_PER_RAD[0],
              'Open loop: u_x = gain r_x (default: 1 / Eq. 27 DC gain) [V/rad]', -1e7, 1e7),
    ParamSpec('open_loop.gain_y_v_per_rad', DEFAULT_GAINS_V_PER_RAD[1],
              'Open loop: u_y = gain r_y (default: 1 / Eq. 27 DC gain) [V/rad]', -1e7, 1e7),
    ParamSpec('diagnostics_every_steps', 1,
              'Publish diagnostics every this many steps [steps]', 1, 1_000_000),
    ParamSpec('start_timeout_s', 30.0, 'Wall time allowed for the start handshake [s]',
              0.1, 3600.0),
)


def _gains(values, axis: str) -> PidGains:
    prefix = f'pid_{axis}.'
    return PidGains(values[prefix + 'kp_v_per_rad'], values[prefix + 'ki_v_per_rad_s'],
                    values[prefix + 'kd_v_s_per_rad'], values[prefix + 'derivative_filter_s'])


def make_control_law(values: Dict[str, Any], sample_period_s: float):
    """The control law of ``values`` (names of ``PARAMETERS``) at Ts [s]."""
    if values['control_law'] == 'open_loop':
        return OpenLoop((values['open_loop.gain_x_v_per_rad'],
                         values['open_loop.gain_y_v_per_rad']), values['u_limit_v'])
    return IndependentPid(_gains(values, 'x'), _gains(values, 'y'), sample_period_s,
                          values['u_limit_v'])
