"""The simulated stage: drive chain → coupled 2×2 dynamics (Eq. 27, exact ZOH) → sensors.

One step of the lockstep loop, with x the 8-state realisation of Eq. 27
(:mod:`pos_stage_model.model`), whose state per path is that path's tilt and tilt rate::

    θ(k)      = C x(k) + d(k)             true tilt [rad], d = base vibration (off by default)
    θ_m(k)    = sensors(θ(k))             measured tilt [rad] (noise, quantisation, delay)
    u_eff(k)  = drive(u(k))               saturation, amplifier, stacks, hysteresis, creep
    x(k+1)    = Ad x(k) + Bd u_eff(k)

θ(k) does not depend on u(k) (Eq. 27 is strictly proper), so the measurement of step k is
available before the command for step k is computed.

Loaded antenna (:func:`pos_stage_model.model.loaded_model`): the plant can switch to the
loaded dynamics at a given step; the state is physical (tilt and tilt rate of each path), so
both stay continuous across the switch.

Randomness (sensor noise, vibration phases and noise) comes from one seed, split into
independent streams, so the same configuration and seed give the same numbers bit for bit.
"""

import math
from dataclasses import dataclass, field
from typing import Any, Dict, Optional

import numpy as np

from pos_common.param_spec import parameter_fields, params_file_values
from pos_plant_sim.disturbance import BaseVibration, DisturbanceConfig
from pos_plant_sim.drive import CreepConfig, DriveConfig, amplifier_steps, creep_lags
from pos_plant_sim.errors import StageConfigError
from pos_plant_sim.hysteresis import HysteresisConfig, make_hysteresis
from pos_plant_sim.kernels import (COUNTS, OUTPUTS, SETTINGS, PlantState, plant_advance,
                                   plant_observe, plant_run)
from pos_plant_sim.sensor import SensorConfig
from pos_plant_sim.parameters import NODE_NAME, PARAMETERS
from pos_stage_model.model import (PathScales, discretize, eq27_model, loaded_model,
                                   random_path_scales, scaled_model)
from pos_stage_model.errors import StageModelError
from pos_stage_model.units import URAD

__all__ = ['PlantConfig', 'AntennaConfig', 'StagePlant', 'PlantOutputs', 'plant_config',
           'plant_config_from_file']


@dataclass(frozen=True)
@parameter_fields(PARAMETERS, prefix='antenna_', error=StageConfigError,
                  names={'loaded_frequency_hz': 'loaded_frequency_hz'})
class AntennaConfig:
    """The antenna load.

    Defaults and ranges come from the parameters ``antenna_load_at_s`` and
    ``loaded_frequency_hz`` (:mod:`pos_plant_sim.parameters`).

    Attributes
    ----------
    load_at_s : float
        Simulated time at which the antenna is mounted [s]; 0 = loaded from the start,
        negative = never.
    loaded_frequency_hz : float > 0
        Tilt-mode frequency of the xx path with the antenna mounted [Hz] (FEA: 87 Hz).
    """

    load_at_s: float
    loaded_frequency_hz: float


@dataclass(frozen=True)
class PlantConfig:
    """Settings of the simulated stage.

    Attributes
    ----------
    sample_period_s : float > 0
        Loop period Ts [s] (the paper's is 1e-4 s).
    drive : DriveConfig
    sensor : SensorConfig
    antenna : AntennaConfig
    disturbance : DisturbanceConfig
    path_scales : PathScales
        How this stage differs from Eq. 27: each path's gain, frequency and damping factors.
    perturbation_percent : float in [0, 50]
        A further random factor in [1 − p/100, 1 + p/100] on each of the 12, drawn from the
        seed (its own stream, so noise and vibration are those of the unperturbed stage).
    seed : int
        Seed of all the plant's randomness.
    """

    sample_period_s: float = 1e-4
    drive: DriveConfig = field(default_factory=DriveConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    antenna: AntennaConfig = field(default_factory=AntennaConfig)
    disturbance: DisturbanceConfig = field(default_factory=DisturbanceConfig)
    path_scales: PathScales = field(default_factory=PathScales)
    perturbation_percent: float = 0.0
    seed: int = 0

    def __post_init__(self):
        if not 0 < self.sample_period_s <= 0.01:
            raise StageConfigError(
                f'sample_period_s = {self.sample_period_s!r}: must be in (0, 0.01] s')
        if not 0 <= self.perturbation_percent <= 50:
            raise StageConfigError(f'model_perturbation_percent = '
                                   f'{self.perturbation_percent!r}: must be in [0, 50] %')

    def effective_path_scales(self) -> PathScales:
        """The path factors of this stage: ``path_scales`` times the seeded draw."""
        if self.perturbation_percent == 0:
            return self.path_scales
        stream = np.random.SeedSequence(self.seed).spawn(3)[2]
        return self.path_scales.times(random_path_scales(self.perturbation_percent,
                                                         np.random.default_rng(stream)))

    @property
    def load_step(self) -> float:
        """Step at which the antenna is mounted (inf: never)."""
        if self.antenna.load_at_s < 0:
            return math.inf
        return round(self.antenna.load_at_s / self.sample_period_s)


@dataclass
class PlantOutputs:
    """What the plant shows at step k (all SI)."""

    step: int
    theta_rad: np.ndarray          # true tilt (2,), disturbance included
    omega_rad_s: np.ndarray        # stage tilt rate (2,)
    measured_rad: np.ndarray       # measured tilt (2,)
    sensor_readings_m: np.ndarray  # (4,) in SENSOR_LAYOUT order
    u_applied_v: np.ndarray        # amplifier swing / G_amp over the previous step (2,)
    stack_voltage_v: np.ndarray    # (4,) FM-1..FM-4
    disturbance_rad: np.ndarray    # base-vibration tilt included in theta (2,)
    antenna_loaded: bool
    u_effective_v: np.ndarray      # the input that drove Eq. 27 over the previous step (2,)


_BLOCK_ROWS = 4096
_NEVER = 2**62


class StagePlant:
    """The simulated stage, stepped one sample at a time (:mod:`pos_plant_sim.kernels`).

    Parameters
    ----------
    config : PlantConfig
    noise_rows : int, optional
        Rows of sensor noise drawn at a time (see :meth:`reserve`).

    Attributes
    ----------
    state : PlantState
        Everything the kernels read and write (for a compiled loop: :meth:`reserve` first).
    unloaded_model, loaded_model : pos_stage_model.model.DiscreteModel
        The discrete Eq. 27 dynamics without and with the antenna.
    """

    def __init__(self, config: PlantConfig, noise_rows: int = _BLOCK_ROWS):
        self.config = config
        ts = config.sample_period_s
        nominal = eq27_model()
        scales = config.effective_path_scales()
        # Loaded from the nominal stage, then perturbed: the antenna scales this stage's
        # frequencies, so a stiffer path stays stiffer once loaded.
        self.unloaded_model = discretize(scaled_model(nominal, scales), ts)
        self.loaded_model = discretize(scaled_model(
            loaded_model(nominal, config.antenna.loaded_frequency_hz), scales), ts)
        models = (self.unloaded_model, self.loaded_model)
        sensor_seed, vibration_seed = np.random.SeedSequence(config.seed).spawn(2)
        self._sensor_rng = np.random.default_rng(sensor_seed)
        self._noise_rows = int(noise_rows)
        vibration = BaseVibration(config.disturbance, ts, np.random.default_rng(vibration_seed))
        self._vibration = vibration
        d, s = config.drive, config.sensor
        self.hysteresis = make_hysteresis(d.hysteresis, d.stroke_v)
        hysteresis_model, thresholds = self.hysteresis.kernel_settings()
        decay, creep_weight = creep_lags(d.creep, ts)
        lowpass, max_swing_step = amplifier_steps(d, ts)
        settings = np.zeros(1, dtype=SETTINGS)
        load_step = config.load_step
        settings[0] = (
            _NEVER if load_step == math.inf else int(load_step), s.delay_steps,
            d.creep.per_decade > 0, vibration.enabled, vibration.noisy, s.noise_rms_m > 0,
            s.quantization_m > 0, d.u_limit_v, d.amplifier_gain, lowpass, max_swing_step,
            d.bias_voltage_v, d.stack_voltage_max_v, creep_weight, s.baseline_m, s.standoff_m,
            s.noise_rms_m, s.quantization_m, ts)
        out = np.zeros(1, dtype=OUTPUTS)
        out[0]['stack_voltage'] = d.bias_voltage_v
        self.state = PlantState(
            x=np.zeros(8), ad=np.array([m.ad for m in models]),
            bd=np.array([m.bd for m in models]), c=np.array([m.c for m in models]),
            c_rate=np.array([m.c_rate for m in models]), swing=np.zeros(2),
            hysteresis=self.hysteresis.initial_state(), thresholds=thresholds,
            model=hysteresis_model, lags=np.zeros((4, len(decay))), decay=decay,
            ring=np.full((max(s.delay_steps, 1), 4), s.standoff_m),
            tone_amplitude=vibration.amplitudes, tone_frequency=vibration.frequencies,
            tone_phase=vibration.phases, sensor_noise=np.zeros((0, 4)),
            vibration_noise=np.zeros((0, 2)), settings=settings,
            counts=np.zeros(1, dtype=COUNTS), out=out, scratch=np.zeros(16))
        self.reserve(1)
        plant_observe(self.state)

    def reserve(self, steps: int) -> None:
        """Make sure the noise for the next ``steps`` steps is drawn: a block of N steps
        needs N rows of each noise that is on, from the current row on. Rows are drawn in
        the order of the steps (the vibration's in its blocks of 1024), so the numbers do
        not depend on how a run is cut into blocks."""
        state, counts = self.state, self.state.counts[0]
        settings = state.settings[0]
        if settings['sensor_noise']:
            row = int(counts['noise_row'])
            short = steps - (len(state.sensor_noise) - row)
            if short > 0:
                drawn = self._sensor_rng.standard_normal((max(short, self._noise_rows), 4))
                state = state._replace(sensor_noise=np.concatenate(
                    [state.sensor_noise[row:], drawn]))
                counts['noise_row'] = 0
        if settings['vibration'] and settings['vibration_noise']:
            row = int(counts['vibration_row'])
            blocks = [state.vibration_noise[row:]]
            while sum(len(block) for block in blocks) < steps:
                blocks.append(self._vibration.next_noise_block())
            if len(blocks) > 1:
                state = state._replace(vibration_noise=np.ascontiguousarray(
                    np.concatenate(blocks)))
                counts['vibration_row'] = 0
        self.state = state

    @property
    def step_index(self) -> int:
        return int(self.state.counts[0]['step'])

    @property
    def rejected_inputs(self) -> int:
        """Commands rejected for a non-finite value (the last valid one applied instead)."""
        return int(self.state.counts[0]['rejected'])

    @property
    def antenna_loaded(self) -> bool:
        return bool(self.state.out[0]['loaded'])

    @property
    def hysteresis_state(self) -> np.ndarray:
        """Flattened hysteresis state of the stacks, named by ``hysteresis_layout``."""
        return self.state.hysteresis.copy()

    @property
    def hysteresis_layout(self) -> str:
        return self.hysteresis.layout

    @property
    def model(self):
        """The discrete dynamics in effect at the current step."""
        return self.loaded_model if self.antenna_loaded else self.unloaded_model

    def outputs(self) -> PlantOutputs:
        """Truth and measurement at the current step."""
        out = self.state.out[0]
        return PlantOutputs(
            step=self.step_index, theta_rad=out['theta'].copy(),
            omega_rad_s=out['omega'].copy(), measured_rad=out['measured'].copy(),
            sensor_readings_m=out['readings'].copy(), u_applied_v=out['u_applied'].copy(),
            stack_voltage_v=out['stack_voltage'].copy(),
            disturbance_rad=out['disturbance'].copy(), antenna_loaded=bool(out['loaded']),
            u_effective_v=out['u_effective'].copy())

    def advance(self, u_v) -> None:
        """Apply control signal ``u_v`` (2,) [V] over one period; step k → k+1.

        A command with a non-finite value is rejected (counted in ``rejected_inputs``): the
        last valid one is applied instead, 0 V before any, so no input whatsoever makes the
        stage's state non-finite (the drive chain clips every finite value).
        """
        self.reserve(1)
        plant_advance(float(u_v[0]), float(u_v[1]), self.state)

    def simulate(self, u_sequence_v: np.ndarray, measured: bool = False) -> np.ndarray:
        """Run from the current state over ``u_sequence_v`` (N, 2); return θ (N, 2) [rad].

        θ[k] is the true tilt at step k, before u[k] is applied (the measured tilt with
        ``measured=True``).
        """
        u = np.ascontiguousarray(u_sequence_v, dtype=float).reshape(-1, 2)
        theta, measured_rad = np.empty_like(u), np.empty_like(u)
        self.reserve(len(u))
        plant_run(u, self.state, theta, measured_rad)
        return measured_rad if measured else theta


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
    try:
        scales = PathScales(tuple(v['path_gain_scale']), tuple(v['path_frequency_scale']),
                            tuple(v['path_damping_scale']))
    except StageModelError as error:
        raise StageConfigError(str(error)) from None
    return PlantConfig(sample_period_s=sample_period_s, drive=drive, sensor=sensor,
                       antenna=antenna, disturbance=disturbance, path_scales=scales,
                       perturbation_percent=v['model_perturbation_percent'], seed=seed)


def plant_config_from_file(path, sample_period_s: float = 1e-4, seed: int = 0,
                           overrides: Optional[Dict[str, Any]] = None) -> PlantConfig:
    """PlantConfig from a plant params file (as the node would read it), Ts and seed."""
    return plant_config(params_file_values(path, NODE_NAME, PARAMETERS, overrides),
                        sample_period_s, seed)
