"""Open-loop drive: u(k) = K r(k+1), for identification and hysteresis measurements.

No feedback: the measurement is ignored, so what the stage does is the plant's alone
(hysteresis loops, chirp responses). K per axis [V/rad]; the default
(``open_loop.gain_*_v_per_rad``) is the inverse of Eq. 27's DC gain on that axis (240.6 and
235.0 µrad/V), so a reference of r gives about r of tilt at low frequency without
hysteresis.
"""

from typing import Any, List, Mapping, Sequence, Tuple

import numpy as np

from pos_common.errors import ConfigError
from pos_common.message_constants import HEALTH_OK, SOURCE_OPEN_LOOP
from pos_controller.law import LawOutput, SampleDefence, WithoutEstimator

__all__ = ['OpenLoop', 'OPEN_LOOP_TERM_LAYOUT']

OPEN_LOOP_TERM_LAYOUT = 'feedforward_x,feedforward_y'


class OpenLoop(WithoutEstimator):
    """u = clip(K r, ±u_limit); same interface as :class:`~pos_controller.pid.IndependentPid`."""

    source = SOURCE_OPEN_LOOP
    health = HEALTH_OK
    term_layout = OPEN_LOOP_TERM_LAYOUT

    def __init__(self, gains_v_per_rad, u_limit_v: float = 5.0):
        self.gains = np.asarray(gains_v_per_rad, dtype=float)
        self.u_limit_v = u_limit_v
        self.defence = SampleDefence(len(OPEN_LOOP_TERM_LAYOUT.split(',')))
        self.events: List[Tuple[str, str]] = []

    def update(self, reference_rad, measurement_rad) -> LawOutput:
        """Return (u (2,) [V], saturated (2,) bool, terms (2,) [V]); the measurement is not
        used, a non-finite reference is ignored (the last input held)."""
        held = self.defence.held(reference_rad, (0.0, 0.0), self.events)
        if held is not None:
            return held
        demand = self.gains * np.asarray(reference_rad, dtype=float)
        u = np.clip(demand, -self.u_limit_v, self.u_limit_v)
        return self.defence.remember(LawOutput(u, list(np.abs(demand) > self.u_limit_v),
                                               demand))

    def retune(self, values: Mapping[str, Any], changed: Sequence[str]) -> None:
        """Nothing of the open loop changes while running; ``control_law`` cannot switch."""
        if 'control_law' in changed and values['control_law'] != 'open_loop':
            raise ConfigError(f"parameter 'control_law' = {values['control_law']!r}: this run "
                              "started with 'open_loop', which cannot switch at run time")
