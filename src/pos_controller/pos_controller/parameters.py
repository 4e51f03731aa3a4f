"""The controller node's parameters (ROS-free), the law they build, and live retuning.

``PARAMETERS`` is what ``controller_node`` declares; :func:`make_control_law` builds the law
for a run; :func:`retune` applies a parameter changed while running (what ``ros2 param set``
does through the SetParameters service). Laws have ``update(reference, measured) →
(u, saturated, terms)``, ``source`` (DriveCommand SOURCE_*) and ``term_layout``.

``control_law`` ``mvstc`` and ``pid`` both build the supervised controller
(:mod:`pos_controller.supervisor`): MVSTC under its guard with the PID as fallback; the
parameter selects which one drives and can be switched at run time, bumplessly.
"""

from typing import Any, Dict

from pos_common.errors import ConfigError
from pos_common.param_spec import ParamSpec
from pos_controller.mvstc import (ESTIMATORS, FORMS, INITIAL_MODELS, WEIGHTINGS, Mvstc,
                                  MvstcConfig)
from pos_controller.open_loop import DEFAULT_GAINS_V_PER_RAD, OpenLoop
from pos_controller.pid import IndependentPid, PidGains
from pos_controller.supervisor import GuardConfig, SupervisedController

__all__ = ['PARAMETERS', 'CONTROL_LAWS', 'make_control_law', 'retune', 'NODE_NAME',
           'RETUNABLE']

NODE_NAME = 'controller'
CONTROL_LAWS = ('pid', 'mvstc', 'open_loop')


def _pid_parameters(axis: str):
    return (
        ParamSpec(f'pid_{axis}.kp_v_per_rad', 0.0, f'PID proportional gain, {axis} [V/rad]',
                  0.0, 1e9, read_only=False),
        ParamSpec(f'pid_{axis}.ki_v_per_rad_s', 2.3e5,
                  f'PID integral gain, {axis} [V/(rad s)]', 0.0, 1e12, read_only=False),
        ParamSpec(f'pid_{axis}.kd_v_s_per_rad', 0.0, f'PID derivative gain, {axis} [V s/rad]',
                  0.0, 1e6, read_only=False),
        ParamSpec(f'pid_{axis}.derivative_filter_s', 2e-4,
                  f'PID derivative low-pass time constant, {axis} [s]', 0.0, 1.0,
                  read_only=False),
    )


_M = MvstcConfig()
_G = GuardConfig()

PARAMETERS = (
    ParamSpec('control_law', 'pid',
              "Control law; 'pid' and 'mvstc' can be switched while running (bumpless)",
              choices=CONTROL_LAWS, read_only=False),
    ParamSpec('u_limit_v', 5.0, 'Output saturation per axis [V]', 0.1, 10.0),
    *_pid_parameters('x'),
    *_pid_parameters('y'),
    ParamSpec('mvstc.form', _M.form, 'MVSTC self-tuning form (implicit needs weighting paper)',
              choices=FORMS),
    ParamSpec('mvstc.weighting', _M.weighting, 'MVSTC input weighting of the cost',
              choices=WEIGHTINGS),
    ParamSpec('mvstc.initial_model', _M.initial_model, 'MVSTC initial model',
              choices=INITIAL_MODELS),
    ParamSpec('mvstc.mu', _M.mu, "MVSTC: Lambda = mu I of weighting 'paper' [urad/V]",
              0.0, 1e4, read_only=False),
    ParamSpec('mvstc.rho', _M.rho,
              "MVSTC: relative weight of U - U_ss (weighting 'relative_steady_state') [-]",
              0.0, 1e6, read_only=False),
    ParamSpec('mvstc.forgetting', _M.forgetting, 'MVSTC: RLS forgetting factor [-]',
              0.9, 1.0, read_only=False),
    ParamSpec('mvstc.initial_covariance_y', _M.initial_covariance_y,
              'MVSTC: initial (and largest) variance of the Y coefficients [-]', 1e-30, 1e6),
    ParamSpec('mvstc.initial_covariance_u', _M.initial_covariance_u,
              'MVSTC: initial (and largest) variance of the U coefficients [urad^2/V^2]',
              1e-30, 1e6),
    ParamSpec('mvstc.initial_covariance_c', _M.initial_covariance_c,
              'MVSTC: initial (and largest) variance of the constant term [urad^2]',
              1e-30, 1e8),
    ParamSpec('mvstc.drift_y', _M.drift_y,
              'MVSTC: random-walk variance per step of the Y coefficients [-]', 0.0, 1.0),
    ParamSpec('mvstc.drift_u', _M.drift_u,
              'MVSTC: random-walk variance per step of the U coefficients [urad^2/V^2]',
              0.0, 1e4),
    ParamSpec('mvstc.drift_c', _M.drift_c,
              'MVSTC: random-walk variance per step of the constant term [urad^2]', 0.0, 1e6),
    ParamSpec('mvstc.noise_variance_urad2', _M.noise_variance_urad2,
              'MVSTC: variance of the equation error [urad^2]', 1e-6, 1e6),
    ParamSpec('mvstc.dead_zone_urad', _M.dead_zone_urad,
              'MVSTC: no RLS update while |prediction error| is below this [urad]', 0.0, 1e3),
    ParamSpec('mvstc.b0_min_fraction', _M.b0_min_fraction,
              'MVSTC: B0 diagonal kept above this fraction of its initial value [-]', 1e-6, 1.0),
    ParamSpec('mvstc.max_coupling', _M.max_coupling,
              'MVSTC: |B0 off-diagonal| kept below this fraction of the diagonal [-]', 0.0, 0.9),
    ParamSpec('mvstc.measurement_delay_steps', _M.measurement_delay_steps,
              'MVSTC: measurement delay the predictor assumes (match the sensor) [samples]',
              0, 10),
    ParamSpec('mvstc.estimator', _M.estimator,
              'MVSTC: RLS estimator (instrumental_variable is consistent under sensor noise)',
              choices=ESTIMATORS),
    ParamSpec('mvstc.instrument_reset_urad', _M.instrument_reset_urad,
              'MVSTC: largest gap between the instruments\' model and the measurement [urad]',
              1e-3, 1e6),
    ParamSpec('mvstc.rho_gain_exponent', _M.rho_gain_exponent,
              'MVSTC: rho scales with (|B0| / |B0 initial|) to this power [-]', -2.0, 2.0,
              read_only=False),
    ParamSpec('guard.enabled', _G.enabled, 'Fall back to PID when the estimator fails'),
    ParamSpec('guard.max_prediction_error_urad', _G.max_prediction_error_urad,
              'Guard: prediction error limit [urad]', 1e-3, 1e6),
    ParamSpec('guard.error_steps', _G.error_steps,
              'Guard: steps above the limit that trip the fallback [steps]', 1, 1_000_000),
    ParamSpec('guard.max_parameter_jump', _G.max_parameter_jump,
              'Guard: largest relative parameter change in one step [-]', 1e-6, 1e6),
    ParamSpec('guard.saturated_steps', _G.saturated_steps,
              'Guard: steps of saturation that trip the fallback [steps]', 1, 1_000_000),
    ParamSpec('guard.handback_s', _G.handback_s,
              'Guard: decay time of the input offset when MVSTC takes over again [s]',
              0.0, 10.0),
    ParamSpec('open_loop.gain_x_v_per_rad', DEFAULT_GAINS_V_PER_RAD[0],
              'Open loop: u_x = gain r_x (default: 1 / Eq. 27 DC gain) [V/rad]', -1e7, 1e7),
    ParamSpec('open_loop.gain_y_v_per_rad', DEFAULT_GAINS_V_PER_RAD[1],
              'Open loop: u_y = gain r_y (default: 1 / Eq. 27 DC gain) [V/rad]', -1e7, 1e7),
    ParamSpec('diagnostics_every_steps', 1,
              'Publish diagnostics every this many steps [steps]', 1, 1_000_000),
    ParamSpec('start_timeout_s', 30.0, 'Wall time allowed for the start handshake [s]',
              0.1, 3600.0),
)

RETUNABLE = tuple(spec.name for spec in PARAMETERS if not spec.read_only)


def _gains(values, axis: str) -> PidGains:
    prefix = f'pid_{axis}.'
    return PidGains(values[prefix + 'kp_v_per_rad'], values[prefix + 'ki_v_per_rad_s'],
                    values[prefix + 'kd_v_s_per_rad'], values[prefix + 'derivative_filter_s'])


def _mvstc_config(values) -> MvstcConfig:
    fields = {name: values[f'mvstc.{name}'] for name in MvstcConfig.__dataclass_fields__
              if f'mvstc.{name}' in values}
    return MvstcConfig(**fields, u_limit_v=values['u_limit_v'])


def make_control_law(values: Dict[str, Any], sample_period_s: float):
    """The control law of ``values`` (names of ``PARAMETERS``) at Ts [s].

    Raises
    ------
    ConfigError
        A combination the laws cannot build (e.g. implicit form with another weighting).
    """
    if values['control_law'] == 'open_loop':
        return OpenLoop((values['open_loop.gain_x_v_per_rad'],
                         values['open_loop.gain_y_v_per_rad']), values['u_limit_v'])
    pid = IndependentPid(_gains(values, 'x'), _gains(values, 'y'), sample_period_s,
                         values['u_limit_v'])
    try:
        mvstc = Mvstc(_mvstc_config(values), sample_period_s)
    except ValueError as error:
        raise ConfigError(f"parameters 'mvstc.*': {error}") from None
    guard = GuardConfig(**{name: values[f'guard.{name}']
                           for name in GuardConfig.__dataclass_fields__})
    return SupervisedController(mvstc, pid, guard, values['control_law'])


def retune(law, values: Dict[str, Any], name: str, value) -> None:
    """Apply ``name`` = ``value`` (already checked against its spec) to a running ``law``.

    ``values`` is updated too. Raises ConfigError for a change the running law cannot take.
    """
    if not isinstance(law, SupervisedController):
        if name == 'control_law' and value != values['control_law']:
            raise ConfigError(f"parameter 'control_law' = {value!r}: this run started with "
                              f"'{values['control_law']}', which cannot switch at run time")
        values[name] = value
        return
    if name == 'control_law':
        if value == 'open_loop':
            raise ConfigError("parameter 'control_law' = 'open_loop': switch only between "
                              "'pid' and 'mvstc' while running")
        law.select(value)
    elif name.startswith('pid_'):
        axis = name[4]
        trial = dict(values, **{name: value})
        law.pid.axes['xy'.index(axis)].retune(_gains(trial, axis))
    elif name.startswith('mvstc.'):
        law.mvstc.retune(**{name.split('.', 1)[1]: value})
    values[name] = value
