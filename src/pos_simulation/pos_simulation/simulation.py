"""The lockstep loop without ROS: plant, control law and reference in one process.

Step k exactly as the nodes do it: the plant shows its measurement of step k, the law
answers with u(k) aiming at r((k+1)·Ts), the plant applies u(k) over [k·Ts, (k+1)·Ts).
The result is a :class:`~pos_analysis.summary.RunData`, so the same metrics apply as to a
recording. For fast, deterministic tests, tuning and sweeps; experiments run through the
nodes.

The plant (:class:`~pos_plant_sim.plant.StagePlant`) and the laws (:mod:`pos_controller.pid`,
:mod:`pos_controller.supervisor`) are compiled kernels, written once. With ``compiled=True``
(the default) the plant and the law run in one numba loop (:mod:`pos_simulation.loop_kernels`);
with ``compiled=False`` both are stepped one step at a time from Python, as the nodes step
them: the same numbers bit for bit (``test/test_kernels.py``).

Either way the safety step (:mod:`pos_controller.safety`) sits between the law and the
plant (its checks on in an experiment, :func:`run_experiment`, as in the nodes; off by
default in :func:`simulate`); once it trips, the run goes on until its ramp has brought the
drive to 0 V and stops there: the data then hold the steps done, and :func:`run_experiment`
says what tripped.
"""

from typing import NamedTuple, Optional, Tuple

import numpy as np

from pos_common.errors import ConfigError

from pos_analysis.summary import RunData
from pos_controller.laws import make_control_law
from pos_controller.open_loop import OpenLoop
from pos_controller.pid import IndependentPid
from pos_controller.supervisor import SupervisedController
from pos_controller.parameters import PARAMETERS as LAW_PARAMETERS
from pos_controller.safety import (SafetyState, SafetyTrip, default_safety,
                                   law_and_safety, safety_state_from_values, safety_trip)
from pos_simulation.loop_kernels import run_open_loop, run_pid, run_supervised
from pos_plant_sim.parameters import PARAMETERS as PLANT_PARAMETERS
from pos_plant_sim.plant import PlantConfig, StagePlant, plant_config
from pos_trajectory.parameters import PARAMETERS as SHAPE_PARAMETERS, shape_from_parameters

__all__ = ['simulate', 'simulate_experiment', 'run_experiment', 'ExperimentRun']


def simulate(plant_config: PlantConfig, law, shape, duration_s: float,
             on_step=None, compiled: bool = True,
             safety: Optional[SafetyState] = None) -> RunData:
    """Run ``law`` on the plant over ``duration_s`` [s] of reference ``shape``.

    ``on_step(k, law)``, if given, is called before each step (to switch or retune; the
    loop then runs step by step from Python). With ``compiled`` (default) plant and law run
    in one compiled loop; with ``compiled=False`` both are stepped from Python, one step at a
    time, as the nodes step them. ``safety`` is stepped after the law; after a trip the
    data end at the step its ramp reached 0 V (:func:`~pos_controller.safety.safety_trip`
    of it says what tripped). By default its checks are off (the law on the stage as given:
    tuning, sweeps, the laws' own tests; the numbers bit for bit as without it); an
    experiment (:func:`run_experiment`, the nodes) has the controller's ``safety.*``.
    """
    ts = plant_config.sample_period_s
    steps = int(round(duration_s / ts))
    rx, ry = shape.sample(np.arange(steps + 1) * ts)
    reference = np.column_stack([rx, ry])
    truth = np.empty((steps, 2))
    measured = np.empty((steps, 2))
    u = np.empty((steps, 2))
    plant = StagePlant(plant_config)
    if safety is None:
        safety = default_safety(law, ts, enabled=False)
    if compiled and on_step is None and isinstance(law, (IndependentPid, SupervisedController,
                                                         OpenLoop)):
        done = _compiled_loop(plant, law, reference, steps, truth, measured, u, safety)
    else:
        done = _stepped_loop(plant, law, reference, on_step, truth, measured, u, safety)
    return RunData('simulation', np.arange(done), truth[:done], measured[:done],
                   reference[:done], u[:done], ts, {}, done)


def _stepped_loop(plant, law, reference, on_step, truth, measured, u, safety) -> int:
    done = safety.status['done']      # views: cheaper to read every step than the records
    theta, measured_now = plant.shown['theta'], plant.shown['measured']
    for k in range(len(u)):
        if on_step is not None:
            on_step(k, law)
        truth[k], measured[k] = theta, measured_now
        law_and_safety(law, reference[k + 1], measured[k], safety, u[k])
        plant.advance(u[k])
        if done[0]:
            return k + 1
    return len(u)


def _compiled_loop(plant, law, reference, steps, truth, measured, u, safety) -> int:
    plant.reserve(steps)
    if isinstance(law, IndependentPid):
        return run_pid(steps, reference, law.state, truth, measured, u, plant.state, safety)
    if isinstance(law, OpenLoop):
        return run_open_loop(steps, reference, law.gains, float(law.u_limit_v), truth,
                             measured, u, plant.state, safety)
    done = 0
    while done < steps and not safety.status[0]['done']:
        # The kernel stops after a step where the guard tripped or MVSTC switched models:
        # reported (and the hand-over decided) here, as the law's update() does, before the
        # next step; or after the step where the safe ramp reached 0 V: the run ends.
        done = run_supervised(done, steps, reference, truth, measured, u, law.state,
                              plant.state, safety)
        law.report()
    return done


class ExperimentRun(NamedTuple):
    """An experiment run without ROS: its data, its law, what tripped the safety step
    (None: nothing) and the safety step's state (its largest amplitudes, its detector)."""

    data: RunData
    law: object
    trip: Optional[SafetyTrip]
    safety: SafetyState


def simulate_experiment(config, duration_s: Optional[float] = None, compiled: bool = True,
                        on_step=None) -> Tuple[RunData, object]:
    """(data, law) of :func:`run_experiment`."""
    run = run_experiment(config, duration_s, compiled, on_step)
    return run.data, run.law


def run_experiment(config, duration_s: Optional[float] = None, compiled: bool = True,
                   on_step=None, hold_after_ramp_s: float = 0.0) -> ExperimentRun:
    """Run an experiment (:class:`~pos_simulation.experiment.ExperimentConfig`) without ROS:
    the plant, controller and trajectory built from the params files and overrides its nodes
    would load, with its Ts and seed, and its safety step. The same numbers as the nodes bit
    for bit (``test/test_hostile.py``, the circle under a flood): for sweeps, tuning and
    report variants. ``hold_after_ramp_s`` [s]: after a trip, the run goes on this long
    at 0 V once the ramp is done (to watch the stage settle; the nodes stop at once).

    Raises
    ------
    ConfigError
        A node is not one of the suite's plant, controller or trajectory, or a value is bad.
    """
    def values(role, specs, extra=None):
        if role not in config.nodes:
            raise ConfigError(f'experiment {config.name!r}: needs a {role!r} node to run '
                              'without ROS')
        return config.nodes[role].values(specs, extra)

    ts = config.sample_period_s
    plant = plant_config(values('plant', PLANT_PARAMETERS), ts, config.seed)
    controller = values('controller', LAW_PARAMETERS,
                        {'switchable': True} if config.switchable else None)
    law = make_control_law(controller, ts)
    safety = safety_state_from_values(controller, ts,
                                      closed_loop=not isinstance(law, OpenLoop))
    if hold_after_ramp_s > 0:
        hold = np.zeros(int(round(hold_after_ramp_s / ts)))
        safety = safety._replace(ramp=np.concatenate([safety.ramp, hold]))
    shape = shape_from_parameters(values('trajectory', SHAPE_PARAMETERS))
    data = simulate(plant, law, shape, config.duration_s if duration_s is None else duration_s,
                    on_step=on_step, compiled=compiled, safety=safety)
    return ExperimentRun(data, law, safety_trip(safety, ts), safety)
