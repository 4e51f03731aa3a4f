"""The plant's parameters (ROS-free): one list for the node, the orchestrator and the tests.

``PARAMETERS`` is what ``plant_node`` declares; :func:`plant_config` turns the values
(from the node, or from a params file via :func:`pos_common.param_spec.params_file_values`)
into a :class:`~pos_plant_sim.plant.PlantConfig`. µrad appear only in names that say so.
"""

from typing import Any, Dict

from pos_common.param_spec import ParamSpec, params_file_values
from pos_common.units import URAD
from pos_plant_sim.disturbance import DisturbanceConfig
from pos_plant_sim.drive import CreepConfig, DriveConfig
from pos_plant_sim.hysteresis import HYSTERESIS_MODELS, MAX_HYSTERESIS_RATIO, HysteresisConfig
from pos_plant_sim.plant import AntennaConfig, PlantConfig
from pos_plant_sim.sensor import SensorConfig

__all__ = ['PARAMETERS', 'plant_config', 'plant_config_from_file', 'NODE_NAME']

NODE_NAME = 'plant'

PARAMETERS = (
    ParamSpec('u_limit_v', 5.0, 'Control-signal saturation per axis [V]', 0.1, 10.0),
    ParamSpec('amplifier_gain', 10.0, 'High-voltage amplifier gain [V/V]', 0.1, 100.0),
    ParamSpec('amplifier_bandwidth_hz', 0.0,
              'Amplifier first-order bandwidth [Hz]; 0 = ideal', 0.0, 1e6),
    ParamSpec('amplifier_slew_rate_v_per_s', 0.0,
              'Amplifier output slew-rate limit [V/s]; 0 = unlimited', 0.0, 1e9),
    ParamSpec('bias_voltage_v', 60.0, 'PZT stack bias voltage [V]', 0.0, 1000.0),
    ParamSpec('stack_voltage_max_v', 120.0, 'PZT stack voltage upper limit [V]', 1.0, 1000.0),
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
    ParamSpec('loaded_frequency_hz', 87.0,
              'Tilt-mode frequency with the antenna mounted (FEA: 87 Hz) [Hz]', 1.0, 5000.0),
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
    ParamSpec('start_timeout_s', 30.0,
              'Wall time allowed for the start handshake [s]', 0.1, 3600.0),
)


def plant_config(values: Dict[str, Any], sample_period_s: float, seed: int) -> PlantConfig:
    """PlantConfig from parameter values (names of ``PARAMETERS``), Ts [s] and the seed."""
    v = values
    hysteresis = HysteresisConfig(
        model=v['hysteresis_model'], ratio=v['hysteresis_ratio'],
        bouc_wen_beta=v['bouc_wen.beta'], bouc_wen_gamma=v['bouc_wen.gamma'],
        bouc_wen_reversal_deadband_v=v['bouc_wen.reversal_deadband_v'],
        pi_operators=v['prandtl_ishlinskii.operators'])
    creep = CreepConfig(per_decade=v['creep_per_decade'], min_time_s=v['creep_min_time_s'],
                        max_time_s=v['creep_max_time_s'])
    drive = DriveConfig(
        u_limit_v=v['u_limit_v'], amplifier_gain=v['amplifier_gain'],
        amplifier_bandwidth_hz=v['amplifier_bandwidth_hz'],
        amplifier_slew_rate_v_per_s=v['amplifier_slew_rate_v_per_s'],
        bias_voltage_v=v['bias_voltage_v'], stack_voltage_max_v=v['stack_voltage_max_v'],
        hysteresis=hysteresis, creep=creep)
    sensor = SensorConfig(baseline_m=v['sensor_baseline_m'], standoff_m=v['sensor_standoff_m'],
                          noise_rms_m=v['sensor_noise_rms_m'],
                          quantization_m=v['sensor_quantization_m'],
                          delay_steps=v['sensor_delay_steps'])
    antenna = AntennaConfig(load_at_s=v['antenna_load_at_s'],
                            loaded_frequency_hz=v['loaded_frequency_hz'])
    disturbance = DisturbanceConfig(
        tone_frequencies_hz=tuple(v['vibration_tone_frequencies_hz']),
        tone_amplitudes_x_rad=tuple(a * URAD for a in v['vibration_tone_amplitudes_x_urad']),
        tone_amplitudes_y_rad=tuple(a * URAD for a in v['vibration_tone_amplitudes_y_urad']),
        noise_rms_rad=v['vibration_noise_rms_urad'] * URAD,
        noise_band_hz=tuple(v['vibration_noise_band_hz']))
    return PlantConfig(sample_period_s=sample_period_s, drive=drive, sensor=sensor,
                       antenna=antenna, disturbance=disturbance, seed=seed)


def plant_config_from_file(path, sample_period_s: float = 1e-4, seed: int = 0,
                           overrides: Dict[str, Any] = None) -> PlantConfig:
    """PlantConfig from a plant params file (as the node would read it), Ts and seed."""
    return plant_config(params_file_values(path, NODE_NAME, PARAMETERS, overrides),
                        sample_period_s, seed)
