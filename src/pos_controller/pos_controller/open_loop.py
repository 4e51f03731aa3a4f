"""Open-loop drive: u(k) = K r(k+1), for identification and hysteresis measurements.

No feedback: the measurement is ignored, so what the stage does is the plant's alone
(hysteresis loops, chirp responses). K per axis [V/rad]; the default is the inverse of
Eq. 27's DC gain on that axis (240.6 and 235.0 µrad/V), so a reference of r gives about r
of tilt at low frequency without hysteresis.
"""

import numpy as np

from pos_common.units import URAD
from pos_plant_sim.stage_model import EQ27_PATHS_URAD

__all__ = ['OpenLoop', 'DEFAULT_GAINS_V_PER_RAD', 'OPEN_LOOP_TERM_LAYOUT']

DEFAULT_GAINS_V_PER_RAD = tuple(1.0 / (EQ27_PATHS_URAD[p].dc_gain * URAD) for p in ('xx', 'yy'))
OPEN_LOOP_TERM_LAYOUT = 'feedforward_x,feedforward_y'


class OpenLoop:
    """u = clip(K r, ±u_limit); same interface as :class:`~pos_controller.pid.IndependentPid`."""

    source = 0  # DriveCommand.SOURCE_OPEN_LOOP
    term_layout = OPEN_LOOP_TERM_LAYOUT

    def __init__(self, gains_v_per_rad, u_limit_v: float = 5.0):
        self.gains = np.asarray(gains_v_per_rad, dtype=float)
        self.u_limit_v = u_limit_v

    def reset(self) -> None:
        pass

    def update(self, reference_rad, measurement_rad):
        """Return (u (2,) [V], saturated (2,) bool, terms (2,) [V])."""
        demand = self.gains * np.asarray(reference_rad, dtype=float)
        u = np.clip(demand, -self.u_limit_v, self.u_limit_v)
        return u, list(np.abs(demand) > self.u_limit_v), demand
