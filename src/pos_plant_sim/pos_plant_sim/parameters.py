"""The plant's parameters (ROS-free): the one source of every default and range.

``PARAMETERS`` is what ``plant_node`` declares, what the orchestrator and the tests read
params files with (:func:`pos_common.param_spec.params_file_values`), and where the
configuration dataclasses of the plant (:mod:`pos_plant_sim.plant`, ``drive``,
``hysteresis``, ``sensor``, ``disturbance``) take their defaults and ranges from;
:func:`pos_plant_sim.plant.plant_config` turns values into a ``PlantConfig``. µrad appear only
in names that say so. This module imports no core of the plant, so the cores can import it.
"""

from pos_common.param_spec import ParamSpec, SpecTable
from pos_stage_model.model import LOADED_FREQUENCY_HZ

__all__ = ['PARAMETERS', 'NODE_NAME', 'HYSTERESIS_MODELS', 'MAX_HYSTERESIS_RATIO']

NODE_NAME = 'plant'

HYSTERESIS_MODELS = ('none', 'bouc_wen', 'prandtl_ishlinskii')
"""Hysteresis models of the stacks (:mod:`pos_plant_sim.hysteresis`)."""

MAX_HYSTERESIS_RATIO = 0.5
"""Largest full-stroke ratio the calibration accepts (PI with 20 operators tops out at 0.53)."""

PARAMETERS = SpecTable((
    ParamSpec('u_limit_v', 5.0, 'Control-signal saturation per axis [V]', 0.1, 10.0),
    ParamSpec('amplifier_gain', 10.0, 'High-voltage amplifier gain [V/V]', 0.1, 100.0),
    ParamSpec('amplifier_bandwidth_hz', 0.0,
              'Amplifier first-order bandwidth [Hz]; 0 = ideal', 0.0, 1e6),
    ParamSpec('amplifier_slew_rate_v_per_s', 0.0,
              'Amplifier output slew-rate limit [V/s]; 0 = unlimited', 0.0, 1e9),
    ParamSpec('bias_voltage_v', 60.0, 'PZT stack bias voltage [V]', 0.0, 1000.0),
    ParamSpec('stack_voltage_max_v', 120.0, 'PZT stack voltage upper limit [V]', 1.0, 1000.0),
    ParamSpec('drive_delay_s', 0.0,
              "Delay from a command to the stage's input changing: whole periods and a "
              'fraction of one, the input held at the previous command until then (a real '
              "loop's I/O latency) [s]", 0.0, 0.01),
    ParamSpec('hysteresis_model', 'none', 'PZT stack hysteresis model',
              choices=HYSTERESIS_MODELS),
    ParamSpec('hysteresis_ratio', 0.13,
              'Hysteresis ratio of a quasi-static full-stroke cycle (gap / peak-to-peak) [-]',
              0.0, MAX_HYSTERESIS_RATIO),
    ParamSpec('bouc_wen.beta', 2.0, 'Bouc-Wen beta per unit of normalised stroke [-]',
              0.0, 100.0),
    ParamSpec('bouc_wen.gamma', 0.5, 'Bouc-Wen gamma per unit of normalised stroke [-]',
              -100.0, 100.0),
    ParamSpec('bouc_wen.reversal_deadband_v', 0.5,
              'Bouc-Wen: play half-width in front of the hysteresis state, so chatter '
              'smaller than this does not erase it; 0 = classic model [V of stack voltage]',
              0.0, 50.0),
    ParamSpec('prandtl_ishlinskii.operators', 20,
              'Prandtl-Ishlinskii: number of play operators, the linear one included [-]',
              2, 500),
    ParamSpec('creep_per_decade', 0.0,
              'PZT creep: drift per decade of time after a step, fraction of the step; '
              '0 = off [-]', 0.0, 0.2),
    ParamSpec('creep_min_time_s', 0.01, 'Creep: start of the logarithmic range [s]',
              1e-4, 1e4),
    ParamSpec('creep_max_time_s', 100.0, 'Creep: end of the logarithmic range [s]',
              1e-3, 1e6),
    ParamSpec('sensor_baseline_m', 0.03,
              'Distance between the two laser sensors of an axis [m]', 1e-4, 1.0),
    ParamSpec('sensor_standoff_m', 0.002, 'Nominal sensor-to-plate gap [m]', 1e-5, 0.1),
    ParamSpec('sensor_noise_rms_m', 0.0, 'White noise of each sensor reading, rms [m]',
              0.0, 1e-4),
    ParamSpec('sensor_quantization_m', 0.0, 'Resolution of each reading; 0 = continuous [m]',
              0.0, 1e-4),
    ParamSpec('sensor_delay_steps', 0, 'Extra delay of the sensor readings [samples]', 0, 100),
    ParamSpec('antenna_load_at_s', -1.0,
              'Time at which the antenna is mounted: 0 = from the start, < 0 = never [s]',
              -1.0, 1e6),
    ParamSpec('loaded_frequency_hz', LOADED_FREQUENCY_HZ,
              'Tilt-mode frequency with the antenna mounted (FEA: 87 Hz) [Hz]', 1.0, 5000.0),
    ParamSpec('model_file', '',
              "The stage's dynamics: a stage-model file (as identify writes it; the unloaded "
              "stage, antenna_mounted: false) instead of Eq. 27; its delays are not used "
              "(drive_delay_s, sensor_delay_steps are the loop's); '' = Eq. 27"),
    ParamSpec('path_gain_scale', [1.0, 1.0, 1.0, 1.0],
              'Model uncertainty: factor on the DC gain of paths xx, xy, yx, yy [-]',
              0.1, 10.0),
    ParamSpec('path_frequency_scale', [1.0, 1.0, 1.0, 1.0],
              'Model uncertainty: factor on the natural frequency of paths xx, xy, yx, yy '
              '(unloaded and loaded) [-]', 0.1, 10.0),
    ParamSpec('path_damping_scale', [1.0, 1.0, 1.0, 1.0],
              'Model uncertainty: factor on the damping ratio of paths xx, xy, yx, yy [-]',
              0.1, 10.0),
    ParamSpec('model_perturbation_percent', 0.0,
              'Model uncertainty: each of the 12 path factors above is further multiplied '
              'by a draw in [1 - p/100, 1 + p/100] from the seed; 0 = none [%]', 0.0, 50.0),
    ParamSpec('vibration_tone_frequencies_hz', [50.0, 100.0, 150.0],
              'Base vibration: frequencies of the sinusoids (e.g. reaction-wheel '
              'harmonics) [Hz]', 1e-3, 5000.0),
    ParamSpec('vibration_tone_amplitudes_x_urad', [0.0, 0.0, 0.0],
              'Base vibration: equivalent tilt amplitude of each sinusoid about x [urad]',
              0.0, 1000.0),
    ParamSpec('vibration_tone_amplitudes_y_urad', [0.0, 0.0, 0.0],
              'Base vibration: equivalent tilt amplitude of each sinusoid about y [urad]',
              0.0, 1000.0),
    ParamSpec('vibration_noise_rms_urad', 0.0,
              'Base vibration: band-limited noise, equivalent tilt rms per axis [urad]',
              0.0, 1000.0),
    ParamSpec('vibration_noise_band_hz', [1.0, 200.0],
              'Base vibration: pass band [low, high] of the noise [Hz]', 1e-3, 5000.0),
    ParamSpec('progress_every_steps', 1000,
              'Publish a RUNNING status every this many steps [steps]', 1, 10_000_000),
    ParamSpec('chunk_steps', 1000,
              'Steps per PlantSamples message of the recording [steps]', 1, 100_000),
    ParamSpec('publish_clock', True,
              'Publish /clock (global: an experiment under a namespace publishes it only if it '
              'says publish_clock: true)'),
    ParamSpec('clock_every_steps', 10,
              'Publish /clock every this many steps (10: 1 kHz of simulated time at 10 kHz) '
              '[steps]', 1, 10_000_000),
    ParamSpec('start_timeout_s', 30.0,
              'Wall time allowed for the start handshake [s]', 0.1, 3600.0),
))
