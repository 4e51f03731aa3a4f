"""The control law a controller's parameter values describe (ROS-free).

``control_law: pid`` builds the plain independent-axis PID
(:class:`~pos_controller.pid.IndependentPid`), unless ``switchable`` is true;
``control_law: mvstc``, and ``pid`` with ``switchable: true``, build the supervised
controller (:mod:`pos_controller.supervisor`): MVSTC under its guard with the PID as
fallback, MVSTC's estimator following the applied input whichever law drives, so that the
law can be switched at run time, bumplessly. ``open_loop`` builds
:class:`~pos_controller.open_loop.OpenLoop`. Every law implements
:class:`~pos_controller.law.ControlLaw`.
"""

from typing import Any, Dict

from pos_controller.law import ControlLaw
from pos_controller.mvstc import MvstcConfig
from pos_controller.open_loop import OpenLoop
from pos_controller.pid import IndependentPid, PidGains
from pos_controller.supervisor import GuardConfig, SupervisedController

__all__ = ['make_control_law', 'mvstc_config']


def mvstc_config(values: Dict[str, Any]) -> MvstcConfig:
    """MvstcConfig from the controller's parameter values (``mvstc.*`` and ``u_limit_v``)."""
    fields = {name: values[f'mvstc.{name}'] for name in MvstcConfig.__dataclass_fields__
              if f'mvstc.{name}' in values}
    return MvstcConfig(**fields, u_limit_v=values['u_limit_v'])


def make_control_law(values: Dict[str, Any], sample_period_s: float) -> ControlLaw:
    """The control law of ``values`` (names of ``PARAMETERS``) at Ts [s].

    Raises
    ------
    ConfigError
        A combination the laws cannot build (e.g. implicit form with another weighting).
    """
    if values['control_law'] == 'open_loop':
        return OpenLoop((values['open_loop.gain_x_v_per_rad'],
                         values['open_loop.gain_y_v_per_rad']), values['u_limit_v'])
    gains = (PidGains.from_values(values, 'x'), PidGains.from_values(values, 'y'))
    if values['control_law'] == 'pid' and not values['switchable']:
        return IndependentPid(*gains, sample_period_s, values['u_limit_v'])
    guard = GuardConfig(**{name: values[f'guard.{name}']
                           for name in GuardConfig.__dataclass_fields__})
    return SupervisedController(mvstc_config(values), gains, guard, sample_period_s,
                                values['control_law'])
