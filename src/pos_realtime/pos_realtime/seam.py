"""The hardware seam: the stage as the real-time loop sees it, and the simulated stage.

A :class:`Stage` reads its sensors (the measured tilt of the current step), takes the drive
voltages for the current period, tells its limits and its safe drive. Implementations:

- :class:`SimulatedStage`: the compiled plant (:class:`pos_plant_sim.plant.StagePlant`) in
  this process, stepped once per :meth:`~Stage.write`; the paced loop
  (:mod:`pos_realtime.loop`) steps its :attr:`~SimulatedStage.kernel_state` without the
  GIL, so a paced run gives the lockstep numbers bit for bit;
- :class:`pos_realtime.remote_stage.RemoteStageClient`: a stage in another process, on its
  own clock, over UDP on the loopback (like a DAQ box or an EtherCAT drive);
- a real DAQ behind the same methods: docs/hardware.md.
"""

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Tuple

import numpy as np

from pos_plant_sim.kernels import PlantState, plant_advance
from pos_plant_sim.plant import PlantConfig, StagePlant
from pos_stage_model.model import STAGE_RANGE_RAD

__all__ = ['Stage', 'StageLimits', 'SimulatedStage', 'SAFE_DRIVE_V']

SAFE_DRIVE_V = (0.0, 0.0)
"""The drive the stage is taken to when the loop stops or trips [V]: none (the stacks at
their bias, the stage at rest at zero tilt)."""


@dataclass(frozen=True)
class StageLimits:
    """What the stage allows: the drive ``±drive_limit_v`` [V] on each axis (commands
    beyond are clipped by the stage) and its tilt range ``±tilt_range_rad`` (x, y) [rad]."""

    drive_limit_v: float
    tilt_range_rad: Tuple[float, float] = STAGE_RANGE_RAD


class Stage(ABC):
    """The stage as the loop sees it, one period at a time: :meth:`read` the sensors of the
    current step, then :meth:`write` its drive (which ends the step)."""

    sample_period_s: float
    """The stage's sample period Ts [s]."""

    @property
    @abstractmethod
    def limits(self) -> StageLimits:
        """The stage's drive and tilt limits."""

    @property
    def safe_drive_v(self) -> np.ndarray:
        """The drive (2,) [V] to take the stage to when stopping (:data:`SAFE_DRIVE_V`)."""
        return np.array(SAFE_DRIVE_V)

    @abstractmethod
    def read(self) -> np.ndarray:
        """The measured tilt (x, y) [rad] of the current step."""

    @abstractmethod
    def write(self, u_v) -> None:
        """Drive (x, y) [V] over the current period; the step ends."""

    @abstractmethod
    def close(self) -> None:
        """Release the stage (its link, its device)."""


class SimulatedStage(Stage):
    """The simulated stage in this process: the plant of ``config`` (its seed, Ts, parts)."""

    NOISE_ROWS = 1 << 16
    """Rows of sensor noise drawn at a time (6.6 s at 10 kHz; the plant node draws 4,096).
    The executor's tick draws them and makes each next piece (the rows not read yet, then
    the new ones) while the loop runs (:meth:`draw_ahead`): made in the loop's hand-over
    between blocks, the copy held the next block's first step 111-243 µs every 4,096 steps,
    and 1.6-1.8 ms every 65,536 (25 steps missed). The same numbers
    (:class:`pos_plant_sim.disturbance.NoiseStream`)."""

    def __init__(self, config: PlantConfig):
        self.plant = StagePlant(config, noise_rows=self.NOISE_ROWS)
        self.sample_period_s = config.sample_period_s
        self._limits = StageLimits(float(config.drive.u_limit_v))

    @property
    def limits(self) -> StageLimits:
        return self._limits

    def read(self) -> np.ndarray:
        return self.plant.state.out[0]['measured'].copy()

    def truth(self) -> np.ndarray:
        """The true tilt (x, y) [rad] of the current step (a simulator's privilege)."""
        return self.plant.state.out[0]['theta'].copy()

    def write(self, u_v) -> None:
        self.plant.reserve(1)
        plant_advance(float(u_v[0]), float(u_v[1]), self.plant.state)

    def close(self) -> None:
        """Nothing to release: the plant is this process's memory."""

    def draw_ahead(self, steps: int) -> None:
        """The noise of the next block of ``steps`` steps drawn now
        (:meth:`StagePlant.draw_noise_ahead`), from a thread other than the loop's:
        :meth:`kernel_state` runs in the loop's hand-over between blocks, where every µs
        delays the next block's first step."""
        self.plant.draw_noise_ahead(steps)

    def kernel_state(self, steps: int) -> PlantState:
        """The plant's state for a compiled block of ``steps`` steps (their noise drawn)."""
        self.plant.reserve(steps)
        return self.plant.state

    @property
    def step_index(self) -> int:
        return self.plant.step_index
