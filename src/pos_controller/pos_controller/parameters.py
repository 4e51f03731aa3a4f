"""The controller node's parameters (ROS-free): the one source of every default and range.

``PARAMETERS`` is what ``controller_node`` declares, what the orchestrator and the tests read
params files with, and where the configuration dataclasses of the laws
(:class:`~pos_controller.mvstc.MvstcConfig`, :class:`~pos_controller.supervisor.GuardConfig`,
:class:`~pos_controller.pid.PidGains`) take their defaults and ranges from.
:func:`pos_controller.laws.make_control_law` builds the law the values describe. This module
imports no control law, so the laws can import it.

The PID defaults are the shipped gains (``config/controller_pid.yaml`` lists the same values;
a test keeps the two equal): how they were found is in ``tools/tune_pid.py``.
"""

from pos_common.param_spec import ParamSpec, SpecTable
from pos_stage_model.model import EQ27_PATHS_URAD, LOADED_FREQUENCY_HZ
from pos_stage_model.units import URAD

__all__ = ['PARAMETERS', 'CONTROL_LAWS', 'NODE_NAME', 'RETUNABLE', 'WEIGHTINGS', 'FORMS',
           'INITIAL_MODELS', 'ESTIMATORS', 'DEFAULT_OPEN_LOOP_GAINS_V_PER_RAD',
           'SAFETY_MODE_FREQUENCY_HZ', 'SAFETY_MODE_DAMPING']

NODE_NAME = 'controller'
CONTROL_LAWS = ('pid', 'mvstc', 'open_loop')
WEIGHTINGS = ('relative_steady_state', 'paper')
FORMS = ('explicit', 'implicit')
INITIAL_MODELS = ('zoh_fit', 'zoh_fit_loaded', 'eq30_printed')
ESTIMATORS = ('least_squares', 'instrumental_variable')

DEFAULT_OPEN_LOOP_GAINS_V_PER_RAD = tuple(1.0 / (EQ27_PATHS_URAD[p].dc_gain * URAD)
                                          for p in ('xx', 'yy'))
"""Open loop's default u = K r: the inverse of Eq. 27's DC gain per axis [V/rad]."""

SAFETY_MODE_FREQUENCY_HZ = EQ27_PATHS_URAD['xx'].natural_frequency_hz
SAFETY_MODE_DAMPING = EQ27_PATHS_URAD['xx'].damping_ratio
"""The tilt mode the safety step's envelope and ramp are for: Eq. 27's Gxx, 710 Hz, ζ 0.008."""

_SHIPPED_PID = {'x': (0.0, 2.10e7, 1.13, 0.0, 0.0, 0.0, 1.0),
                'y': (0.0, 2.21e7, 1.19, 0.0, 0.0, 0.0, 1.0)}
"""Per axis: Kp, Ki, Kd, τ, the notch's f_n (0: none), ζz, ζp."""


def _pid_parameters(axis: str):
    kp, ki, kd, tau, notch_hz, notch_zero, notch_pole = _SHIPPED_PID[axis]
    return (
        ParamSpec(f'pid_{axis}.kp_v_per_rad', kp, f'PID proportional gain, {axis} [V/rad]',
                  0.0, 1e9, read_only=False),
        ParamSpec(f'pid_{axis}.ki_v_per_rad_s', ki,
                  f'PID integral gain, {axis} [V/(rad s)]', 0.0, 1e12, read_only=False),
        ParamSpec(f'pid_{axis}.kd_v_s_per_rad', kd, f'PID derivative gain, {axis} [V s/rad]',
                  0.0, 1e6, read_only=False),
        ParamSpec(f'pid_{axis}.derivative_filter_s', tau,
                  f'PID derivative low-pass time constant, {axis} [s]', 0.0, 1.0,
                  read_only=False),
        ParamSpec(f'pid_{axis}.notch_frequency_hz', notch_hz,
                  f'PID output notch frequency, {axis} [Hz] (0: no notch; below Nyquist)',
                  0.0, 1e6, read_only=False),
        ParamSpec(f'pid_{axis}.notch_zero_damping', notch_zero,
                  f"PID notch zeros' damping, {axis} [1] (depth at the notch: zero / pole "
                  'damping)', 0.0, 10.0, read_only=False),
        ParamSpec(f'pid_{axis}.notch_pole_damping', notch_pole,
                  f"PID notch poles' damping, {axis} [1] (its width)", 1e-3, 1e3,
                  read_only=False),
    )


PARAMETERS = SpecTable((
    ParamSpec('control_law', 'pid',
              "Control law; 'pid' and 'mvstc' can be switched while running (bumpless) when "
              "the law is switchable", choices=CONTROL_LAWS, read_only=False),
    ParamSpec('switchable', False,
              "'pid' runs under MVSTC's supervisor (MVSTC's estimator follows along, so the "
              "law can be switched while running) instead of the plain PID; 'mvstc' always "
              "is (the experiment's switchable: true)"),
    ParamSpec('u_limit_v', 5.0, 'Output saturation per axis [V]', 0.1, 10.0),
    *_pid_parameters('x'),
    *_pid_parameters('y'),
    ParamSpec('mvstc.form', 'explicit', 'MVSTC self-tuning form (implicit needs weighting paper)',
              choices=FORMS),
    ParamSpec('mvstc.weighting', 'relative_steady_state', 'MVSTC input weighting of the cost',
              choices=WEIGHTINGS),
    ParamSpec('mvstc.initial_model', 'zoh_fit', 'MVSTC initial model',
              choices=INITIAL_MODELS),
    ParamSpec('mvstc.mu', 7.5, "MVSTC: Lambda = mu I of weighting 'paper' [urad/V]",
              0.0, 1e4, read_only=False),
    ParamSpec('mvstc.rho', 10.0,
              "MVSTC: relative weight of U - U_ss (weighting 'relative_steady_state') [-]",
              0.0, 1e6, read_only=False),
    ParamSpec('mvstc.forgetting', 1.0, 'MVSTC: RLS forgetting factor [-]',
              0.9, 1.0, read_only=False),
    ParamSpec('mvstc.initial_covariance_y', 1e-8,
              'MVSTC: initial (and largest) variance of the Y coefficients [-]', 1e-30, 1e6),
    ParamSpec('mvstc.initial_covariance_u', 1e-2,
              'MVSTC: initial (and largest) variance of the U coefficients [urad^2/V^2]',
              1e-30, 1e6),
    ParamSpec('mvstc.initial_covariance_c', 100.0,
              'MVSTC: initial (and largest) variance of the constant term [urad^2]',
              1e-30, 1e8),
    ParamSpec('mvstc.drift_y', 0.0,
              'MVSTC: random-walk variance per step of the Y coefficients [-]', 0.0, 1.0),
    ParamSpec('mvstc.drift_u', 0.0,
              'MVSTC: random-walk variance per step of the U coefficients [urad^2/V^2]',
              0.0, 1e4),
    ParamSpec('mvstc.drift_c', 1e-3,
              'MVSTC: random-walk variance per step of the constant term [urad^2]', 0.0, 1e6),
    ParamSpec('mvstc.noise_variance_urad2', 0.5,
              'MVSTC: variance of the equation error [urad^2]', 1e-6, 1e6),
    ParamSpec('mvstc.dead_zone_urad', 0.0,
              'MVSTC: no RLS update while |prediction error| is below this [urad]', 0.0, 1e3),
    ParamSpec('mvstc.outlier_threshold_sigma', 20.0,
              'MVSTC: an RLS sample whose |prediction error| is above this many '
              'sqrt(noise_variance_urad2) is an outlier, not learned if isolated (0: none) '
              '[-]', 0.0, 1e6),
    ParamSpec('mvstc.outlier_window', 20,
              'MVSTC: an outlier is isolated, and not learned, when no other came in this '
              'many samples before it [samples]', 1, 1_000_000_000),
    ParamSpec('mvstc.outlier_warmup_updates', 100,
              'MVSTC: RLS updates before the outlier test begins (the initial model '
              'converging) [-]', 0, 1_000_000_000),
    ParamSpec('mvstc.b0_min_fraction', 1e-3,
              'MVSTC: B0 diagonal kept above this fraction of its initial value [-]', 1e-6, 1.0),
    ParamSpec('mvstc.max_coupling', 0.2,
              'MVSTC: |B0 off-diagonal| kept below this fraction of the diagonal [-]', 0.0, 0.9),
    ParamSpec('mvstc.measurement_delay_steps', 0,
              'MVSTC: measurement delay the predictor assumes (match the sensor) [samples]',
              0, 10),
    ParamSpec('mvstc.estimator', 'instrumental_variable',
              'MVSTC: RLS estimator (instrumental_variable is consistent under sensor noise)',
              choices=ESTIMATORS),
    ParamSpec('mvstc.instrument_reset_urad', 50.0,
              'MVSTC: largest gap between the instruments\' model and the measurement [urad]',
              1e-3, 1e6),
    ParamSpec('mvstc.rho_gain_exponent', 0.0,
              'MVSTC: rho scales with (|B0| / |B0 initial|) to this power [-]', -2.0, 2.0,
              read_only=False),
    ParamSpec('mvstc.observer_pole', 0.0,
              'MVSTC: pole t of the observer polynomial T = (1 - t z^-1)^2 of the predictor; '
              '0 = T = 1, the paper [-]', 0.0, 0.999),
    ParamSpec('mvstc.model_switching', True,
              'MVSTC: hold a second candidate model (the loaded stage, or the unloaded one '
              'if the initial model is the loaded fit) and switch to it when it predicts '
              'better; a switched-to model keeps its dynamics, the constant adapts'),
    ParamSpec('mvstc.alternate_observer_pole', 0.8,
              'MVSTC: observer pole t while the alternate candidate model is active [-]',
              0.0, 0.999),
    ParamSpec('mvstc.alternate_rho', -1.0,
              'MVSTC: rho while the alternate candidate model is active; -1 = mvstc.rho [-]',
              -1.0, 1e6, read_only=False),
    ParamSpec('mvstc.switch_ratio', 0.25,
              'MVSTC: switch when the mean square of the step-to-step change of the other '
              'model\'s prediction error is below this fraction of the active one\'s [-]',
              1e-6, 1.0),
    ParamSpec('mvstc.switch_min_error_urad', 5.0,
              'MVSTC: and only while that change is above this, rms, for the active model '
              '[urad]', 0.0, 1e6),
    ParamSpec('mvstc.switch_time_constant_steps', 20,
              'MVSTC: time constant of the averages that decide a switch, of the other '
              'model\'s constant, and how many steps in a row the other must be better '
              '[steps]', 1, 1_000_000),
    ParamSpec('mvstc.loaded_frequency_hz', LOADED_FREQUENCY_HZ,
              "MVSTC: tilt-mode frequency of the loaded stage that initial_model "
              "'zoh_fit_loaded' fits (FEA: 87 Hz) [Hz]", 1.0, 5000.0),
    ParamSpec('mvstc.model_file', '',
              "MVSTC: stage-model file (as identify writes it; antenna_mounted: false) whose "
              "stage initial_model 'zoh_fit' fits, and 'zoh_fit_loaded' scaled to "
              "loaded_frequency_hz unless loaded_model_file is given; '' = Eq. 27"),
    ParamSpec('mvstc.loaded_model_file', '',
              "MVSTC: stage-model file of the loaded stage (antenna_mounted: true) that "
              "'zoh_fit_loaded' fits: the initial model, or model switching's standby "
              "candidate; '' = the unloaded stage scaled to loaded_frequency_hz"),
    ParamSpec('guard.enabled', True, 'Hand over to a PID checked stable (or hold) when the '
              'estimator fails'),
    ParamSpec('guard.max_prediction_error_urad', 100.0,
              'Guard: prediction error limit [urad]', 1e-3, 1e6),
    ParamSpec('guard.error_steps', 20,
              'Guard: steps above the limit that trip the fallback [steps]', 1, 1_000_000),
    ParamSpec('guard.max_parameter_jump', 2.0,
              'Guard: largest relative parameter change in one step [-]', 1e-6, 1e6),
    ParamSpec('guard.saturated_steps', 1000,
              'Guard: steps of saturation that trip the fallback [steps]', 1, 1_000_000),
    ParamSpec('guard.handback_s', 0.005,
              'Guard: decay time of the input offset when MVSTC takes over again [s]',
              0.0, 10.0),
    ParamSpec('safety.enabled', True,
              'Safety step (pos_controller/safety.py): check the readings (envelope, '
              'growing oscillation, non-finite or out of range) and ramp to 0 V on a trip; '
              'a trip from outside ramps even when false'),
    ParamSpec('safety.envelope_urad', 1300.0,
              'Safety: trip when the predicted amplitude sqrt(theta^2 + (theta_dot/wn)^2) '
              'of an axis is above this [urad]', 1.0, 1e5),
    ParamSpec('safety.mode_frequency_hz', SAFETY_MODE_FREQUENCY_HZ,
              'Safety: frequency of the tilt mode wn / (2 pi) of the predicted amplitude '
              'and the detector (default: Eq. 27 Gxx) [Hz]', 1.0, 5000.0),
    ParamSpec('safety.mode_damping', SAFETY_MODE_DAMPING,
              'Safety: damping ratio of that mode, for the ramp\'s ZVD shaper (default: '
              'Eq. 27 Gxx) [-]', 0.0, 0.99),
    ParamSpec('safety.shaped', True,
              'Safety: shape the ramp with a ZVD shaper for the mode (false: the '
              'raised-cosine ramp alone)'),
    ParamSpec('safety.max_reading_urad', 10000.0,
              'Safety: a reading beyond this is a sensor fault and trips [urad]', 1.0, 1e6),
    ParamSpec('safety.ramp_s', 0.001,
              'Safety: duration of the raised-cosine step from the drive at the trip to '
              '0 V before the ZVD shaper (fastest change pi |u| / (2 ramp_s)) [s]',
              1e-4, 10.0),
    ParamSpec('safety.oscillation.enabled', True,
              'Safety: the growing-oscillation detector (closed loop only)'),
    ParamSpec('safety.oscillation.window_steps', 200,
              'Safety detector: steps per window of the peak of the rate term '
              '|theta_dot / wn| [steps]', 1, 1_000_000),
    ParamSpec('safety.oscillation.windows', 8,
              'Safety detector: trip after the peak rose in this many windows in a row '
              '[-]', 1, 1000),
    ParamSpec('safety.oscillation.growth', 3.0,
              'Safety detector: and grew by at least this factor since the rise began [-]',
              1.0, 1e6),
    ParamSpec('safety.oscillation.floor_urad', 50.0,
              'Safety detector: and is at least this [urad]',
              0.0, 1e6),
    ParamSpec('open_loop.gain_x_v_per_rad', DEFAULT_OPEN_LOOP_GAINS_V_PER_RAD[0],
              'Open loop: u_x = gain r_x (default: 1 / Eq. 27 DC gain) [V/rad]', -1e7, 1e7),
    ParamSpec('open_loop.gain_y_v_per_rad', DEFAULT_OPEN_LOOP_GAINS_V_PER_RAD[1],
              'Open loop: u_y = gain r_y (default: 1 / Eq. 27 DC gain) [V/rad]', -1e7, 1e7),
    ParamSpec('diagnostics_every_steps', 1,
              'Record the loop state (diagnostics) every this many steps [steps]', 1,
              1_000_000),
    ParamSpec('chunk_steps', 1000,
              'Steps per ControllerSamples message of the recording [steps]', 1, 100_000),
    ParamSpec('start_timeout_s', 30.0, 'Wall time allowed for the start handshake [s]',
              0.1, 3600.0),
    ParamSpec('fault_injection.nan_command_step', -1,
              'Fault injection, for testing the plant\'s defence: send NaN instead of the '
              'command of this step (the law is not told); -1 = never [step]', -1, 2**62),
    ParamSpec('fault_injection.nan_diagnostic_step', -1,
              'Fault injection: record NaN for the loop state of this step; -1 = never [step]',
              -1, 2**62),
    ParamSpec('retune_schedule', [''],
              "Live changes to apply at given steps, 'STEP NAME:=VALUE' (YAML value), as "
              'rerun writes them from a recording; applied like a live request before the '
              'step is answered'),
))

RETUNABLE = tuple(spec.name for spec in PARAMETERS if not spec.read_only)
"""Parameters that may change while running (``ros2 param set``)."""
