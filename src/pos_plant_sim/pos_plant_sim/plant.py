"""The simulated stage: drive chain → coupled 2×2 dynamics (Eq. 27, exact ZOH) → sensors.

One step of the lockstep loop, with x the 8-state realisation of Eq. 27
(:mod:`pos_plant_sim.stage_model`), whose state per path is that path's tilt and tilt rate::

    θ(k)      = C x(k) + d(k)             true tilt [rad], d = base vibration (off by default)
    θ_m(k)    = sensors(θ(k))             measured tilt [rad] (noise, quantisation, delay)
    u_eff(k)  = drive(u(k))               saturation, amplifier, stacks, hysteresis, creep
    x(k+1)    = Ad x(k) + Bd u_eff(k)

θ(k) does not depend on u(k) (Eq. 27 is strictly proper), so the measurement of step k is
available before the command for step k is computed.

Loaded antenna: the 970 g antenna lowers the tilt modes to about 87 Hz (the paper's FEA).
Its inertia multiplies the stage's by s⁻² with s = f_loaded / f_xx (710 Hz), so every path
keeps its damping ratio and DC gain: a0 → s² a0, a1 → s a1, gain → s² gain. The plant
can switch to the loaded dynamics at a given step; the state is physical (tilt and tilt
rate of each path), so both stay continuous across the switch.

Randomness (sensor noise, vibration phases and noise) comes from one seed, split into
independent streams, so the same configuration and seed give the same numbers bit for bit.
"""

import math
from dataclasses import dataclass, field

import numpy as np

from pos_plant_sim.disturbance import BaseVibration, DisturbanceConfig
from pos_plant_sim.drive import DriveChain, DriveConfig
from pos_plant_sim.errors import StageConfigError
from pos_plant_sim.sensor import DifferentialSensors, SensorConfig
from pos_plant_sim.stage_model import (ContinuousStageModel, SecondOrderPath, discretize,
                                       eq27_model)

__all__ = ['PlantConfig', 'AntennaConfig', 'StagePlant', 'PlantOutputs', 'loaded_model']


@dataclass(frozen=True)
class AntennaConfig:
    """The antenna load.

    Attributes
    ----------
    load_at_s : float
        Simulated time at which the antenna is mounted [s]; 0 = loaded from the start,
        negative = never.
    loaded_frequency_hz : float > 0
        Tilt-mode frequency of the xx path with the antenna mounted [Hz] (FEA: 87 Hz).
    """

    load_at_s: float = -1.0
    loaded_frequency_hz: float = 87.0

    def __post_init__(self):
        if not 0 < self.loaded_frequency_hz < 5000:
            raise StageConfigError(f'loaded_frequency_hz = {self.loaded_frequency_hz!r}: '
                                   'allowed (0, 5000) Hz')


def loaded_model(unloaded: ContinuousStageModel, frequency_hz: float) -> ContinuousStageModel:
    """Scale every path's natural frequency by f / f_xx, keeping ζ and DC gain."""
    scale = frequency_hz / unloaded.paths['xx'].natural_frequency_hz
    return ContinuousStageModel({
        name: SecondOrderPath(p.gain * scale**2, p.a1 * scale, p.a0 * scale**2)
        for name, p in unloaded.paths.items()})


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
    seed : int
        Seed of all the plant's randomness.
    """

    sample_period_s: float = 1e-4
    drive: DriveConfig = field(default_factory=DriveConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    antenna: AntennaConfig = field(default_factory=AntennaConfig)
    disturbance: DisturbanceConfig = field(default_factory=DisturbanceConfig)
    seed: int = 0

    def __post_init__(self):
        if not 0 < self.sample_period_s <= 0.01:
            raise StageConfigError(
                f'sample_period_s = {self.sample_period_s!r}: must be in (0, 0.01] s')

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


class StagePlant:
    """The simulated stage, stepped one sample at a time."""

    def __init__(self, config: PlantConfig):
        self.config = config
        ts = config.sample_period_s
        unloaded = eq27_model()
        self.unloaded_model = discretize(unloaded, ts)
        self.loaded_model = discretize(loaded_model(unloaded, config.antenna.loaded_frequency_hz),
                                       ts)
        sensor_seed, vibration_seed = np.random.SeedSequence(config.seed).spawn(2)
        self.drive = DriveChain(config.drive, ts)
        self.sensors = DifferentialSensors(config.sensor, np.random.default_rng(sensor_seed))
        self.vibration = BaseVibration(config.disturbance, ts,
                                       np.random.default_rng(vibration_seed))
        self.state = np.zeros(8)
        self.step_index = 0
        self.u_applied_v = np.zeros(2)
        self._outputs = self._observe()

    @property
    def antenna_loaded(self) -> bool:
        return self.step_index >= self.config.load_step

    @property
    def model(self):
        """The discrete dynamics in effect at the current step."""
        return self.loaded_model if self.antenna_loaded else self.unloaded_model

    def outputs(self) -> PlantOutputs:
        """Truth and measurement at the current step (computed once per step)."""
        return self._outputs

    def _observe(self) -> PlantOutputs:
        model = self.model
        disturbance = self.vibration.at(self.step_index)
        theta = model.c @ self.state + disturbance
        readings, measured = self.sensors.read(theta)
        return PlantOutputs(
            step=self.step_index,
            theta_rad=theta,
            omega_rad_s=model.c_rate @ self.state,
            measured_rad=measured,
            sensor_readings_m=readings,
            u_applied_v=self.u_applied_v.copy(),
            stack_voltage_v=self.drive.stack_voltage_v.copy(),
            disturbance_rad=disturbance,
            antenna_loaded=self.antenna_loaded,
        )

    def advance(self, u_v) -> None:
        """Apply control signal ``u_v`` (2,) [V] over one period; step k → k+1."""
        model = self.model
        u_eff = self.drive.apply(np.asarray(u_v, dtype=float))
        self.state = model.ad @ self.state + model.bd @ u_eff
        self.u_applied_v = self.drive.swing_v / self.config.drive.amplifier_gain
        self.step_index += 1
        self._outputs = self._observe()

    def simulate(self, u_sequence_v: np.ndarray, measured: bool = False) -> np.ndarray:
        """Run from the current state over ``u_sequence_v`` (N, 2); return θ (N, 2) [rad].

        θ[k] is the true tilt at step k, before u[k] is applied (the measured tilt with
        ``measured=True``).
        """
        u_sequence_v = np.asarray(u_sequence_v, dtype=float)
        theta = np.empty_like(u_sequence_v)
        for k, u in enumerate(u_sequence_v):
            out = self._outputs
            theta[k] = out.measured_rad if measured else out.theta_rad
            self.advance(u)
        return theta
