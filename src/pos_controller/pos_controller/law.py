"""The interface every control law implements (ROS-free), and what a step returns.

A law is stepped once per lockstep step k: ``update(r(k+1), y(k))`` with the reference it
aims at [rad] and the measurement of step k [rad] returns the control signal u(k) [V] the
plant applies over [k·Ts, (k+1)·Ts). The node holds no control logic: it reads everything it
publishes from this interface (:mod:`pos_controller.controller_node`).
"""

from typing import Any, List, Mapping, NamedTuple, Optional, Protocol, Sequence, Tuple

import numpy as np

__all__ = ['ControlLaw', 'LawOutput', 'Estimates']


class LawOutput(NamedTuple):
    """One step of a law.

    u_v : (2,) control signal after the law's own saturation [V]
    saturated : (2,) whether the unsaturated demand was beyond the limit, per axis
    terms : (n,) internal terms named by the law's ``term_layout`` (units in the names)
    """

    u_v: np.ndarray
    saturated: Sequence[bool]
    terms: np.ndarray


class Estimates(NamedTuple):
    """An adaptive law's model as of this step.

    parameters : (P,) estimates, named by ``parameter_layout`` (µrad and V)
    parameter_layout : comma-separated names
    covariance_diagonal : (P,) their variances
    covariance_trace : trace of the covariance
    prediction_error_rad : (2,) one-step prediction error of the newest measurement [rad]
    """

    parameters: np.ndarray
    parameter_layout: str
    covariance_diagonal: np.ndarray
    covariance_trace: float
    prediction_error_rad: np.ndarray


class ControlLaw(Protocol):
    """A control law (PID, MVSTC under its guard, open loop).

    Attributes
    ----------
    source : int
        ``DriveCommand.SOURCE_*`` of the law driving the stage now.
    term_layout : str
        Names of ``LawOutput.terms``.
    health : int
        ``ControllerDiagnostics.HEALTH_*`` (OK for laws without an estimator).
    """

    source: int
    term_layout: str
    health: int

    def update(self, reference_rad, measured_rad) -> LawOutput:
        """Step k: r(k+1) (2,) [rad] and y(k) (2,) [rad] → u(k)."""

    def take_events(self) -> List[Tuple[str, str]]:
        """(code, text) of what happened since the last call (fallbacks, switches)."""

    def estimates(self) -> Optional[Estimates]:
        """The adaptive model, or None for a law without one."""

    def retune(self, values: Mapping[str, Any], changed: Sequence[str]) -> None:
        """Take the parameters ``changed`` from ``values`` (all of the node's values after
        the change) while running. Checks everything first and raises
        :class:`~pos_common.errors.ConfigError` without changing anything if one of them
        cannot be taken."""
