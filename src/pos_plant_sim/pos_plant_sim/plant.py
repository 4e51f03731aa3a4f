"""The simulated stage: drive chain → coupled 2×2 dynamics (Eq. 27, exact ZOH) → sensors.

One step of the lockstep loop, with x the 8-state realisation of Eq. 27
(:mod:`pos_plant_sim.stage_model`)::

    u_eff(k)  = drive(u(k))                  saturation, amplifier, stacks
    x(k+1)    = Ad x(k) + Bd u_eff(k)
    θ(k)      = C x(k)                      true tilt [rad]
    θ_m(k)    = sensors(θ(k))               measured tilt [rad]

θ(k) does not depend on u(k) (Eq. 27 is strictly proper), so the measurement of step k is
available before the command for step k is computed.
"""

from dataclasses import dataclass, field

import numpy as np

from pos_plant_sim.drive import DriveChain, DriveConfig
from pos_plant_sim.errors import StageConfigError
from pos_plant_sim.sensor import DifferentialSensors, SensorConfig
from pos_plant_sim.stage_model import discretize, eq27_model

__all__ = ['PlantConfig', 'StagePlant', 'PlantOutputs']


@dataclass(frozen=True)
class PlantConfig:
    """Settings of the simulated stage.

    Attributes
    ----------
    sample_period_s : float > 0
        Loop period Ts [s] (the paper's is 1e-4 s).
    drive : DriveConfig
    sensor : SensorConfig
    """

    sample_period_s: float = 1e-4
    drive: DriveConfig = field(default_factory=DriveConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)

    def __post_init__(self):
        if not 0 < self.sample_period_s <= 0.01:
            raise StageConfigError(
                f'sample_period_s = {self.sample_period_s!r}: must be in (0, 0.01] s')


@dataclass
class PlantOutputs:
    """What the plant shows at step k (all SI)."""

    step: int
    theta_rad: np.ndarray          # true tilt (2,)
    omega_rad_s: np.ndarray        # true tilt rate (2,)
    measured_rad: np.ndarray       # measured tilt (2,)
    sensor_readings_m: np.ndarray  # (4,) in SENSOR_LAYOUT order
    u_applied_v: np.ndarray        # effective input applied over the previous step (2,)
    stack_voltage_v: np.ndarray    # (4,) FM-1..FM-4


class StagePlant:
    """The simulated stage, stepped one sample at a time (state in, state out via reset)."""

    def __init__(self, config: PlantConfig):
        self.config = config
        self.model = discretize(eq27_model(), config.sample_period_s)
        self.drive = DriveChain(config.drive)
        self.sensors = DifferentialSensors(config.sensor)
        self.state = np.zeros(8)
        self.step_index = 0
        self.u_applied_v = np.zeros(2)

    def reset(self) -> None:
        """Back to rest at step 0."""
        self.state[:] = 0.0
        self.step_index = 0
        self.u_applied_v[:] = 0.0
        self.drive.reset()

    def outputs(self) -> PlantOutputs:
        """Truth and measurement at the current step."""
        theta = self.model.c @ self.state
        readings, measured = self.sensors.read(theta)
        return PlantOutputs(
            step=self.step_index,
            theta_rad=theta,
            omega_rad_s=self.model.c_rate @ self.state,
            measured_rad=measured,
            sensor_readings_m=readings,
            u_applied_v=self.u_applied_v.copy(),
            stack_voltage_v=self.drive.stack_voltage_v.copy(),
        )

    def advance(self, u_v) -> None:
        """Apply control signal ``u_v`` (2,) [V] over one period; step k → k+1."""
        u_eff = self.drive.apply(np.asarray(u_v, dtype=float))
        self.state = self.model.ad @ self.state + self.model.bd @ u_eff
        self.u_applied_v = u_eff
        self.step_index += 1

    def simulate(self, u_sequence_v: np.ndarray) -> np.ndarray:
        """Run from the current state over ``u_sequence_v`` (N, 2); return θ (N, 2) [rad].

        θ[k] is the true tilt at step k, before u[k] is applied.
        """
        u_sequence_v = np.asarray(u_sequence_v, dtype=float)
        theta = np.empty_like(u_sequence_v)
        for k, u in enumerate(u_sequence_v):
            theta[k] = self.model.c @ self.state
            self.advance(u)
        return theta
