"""The lockstep loop without ROS: plant, control law and reference in one process.

Step k exactly as the nodes do it: the plant shows its measurement of step k, the law
answers with u(k) aiming at r((k+1)·Ts), the plant applies u(k) over [k·Ts, (k+1)·Ts).
The result is a :class:`~pos_analysis.summary.RunData`, so the same metrics apply as to a
recording. For fast, deterministic tests, tuning and sweeps; experiments run through the
nodes.

The plant is the one compiled stage (:class:`~pos_plant_sim.plant.StagePlant`). The laws
run as their numpy reference stepped from Python (``compiled=False``) or as compiled
kernels (``compiled=True``, the default: the plant and the law in one numba loop,
:mod:`pos_experiment.loop_kernels`), which give the same numbers bit for bit
(``test/test_kernels.py``) hundreds of times faster.
"""

from typing import Optional, Tuple

import numpy as np

from pos_common.errors import ConfigError

from pos_analysis.summary import RunData
from pos_common.param_spec import params_file_values
from pos_controller.kernels import CompiledPid, CompiledSupervised, compiled_law
from pos_controller.laws import make_control_law
from pos_controller.open_loop import OpenLoop
from pos_controller.parameters import PARAMETERS as LAW_PARAMETERS
from pos_experiment.loop_kernels import run_open_loop, run_pid, run_supervised
from pos_plant_sim.parameters import PARAMETERS as PLANT_PARAMETERS
from pos_plant_sim.plant import PlantConfig, StagePlant, plant_config
from pos_trajectory.parameters import PARAMETERS as SHAPE_PARAMETERS, shape_from_parameters

__all__ = ['simulate', 'compile_law', 'simulate_experiment']


def compile_law(law):
    """The compiled twin of a reference law (see :func:`pos_controller.kernels.compiled_law`);
    a compiled law as it is."""
    if isinstance(law, (CompiledPid, CompiledSupervised)):
        return law
    return compiled_law(law)


def simulate(plant_config: PlantConfig, law, shape, duration_s: float,
             on_step=None, compiled: bool = True) -> RunData:
    """Run ``law`` on the plant over ``duration_s`` [s] of reference ``shape``.

    ``on_step(k, law)``, if given, is called before each step (to switch or retune; the
    compiled loop then runs step by step from Python). With ``compiled`` (default) a
    reference law is replaced by its compiled twin, which the caller can get with
    :func:`compile_law` beforehand to inspect it afterwards; with ``compiled=False`` the
    numpy reference runs, and a compiled law is refused.
    """
    ts = plant_config.sample_period_s
    steps = int(round(duration_s / ts))
    rx, ry = shape.sample(np.arange(steps + 1) * ts)
    reference = np.column_stack([rx, ry])
    truth = np.empty((steps, 2))
    measured = np.empty((steps, 2))
    u = np.empty((steps, 2))
    if not compiled:
        if isinstance(law, (CompiledPid, CompiledSupervised)):
            raise TypeError('simulate(compiled=False) runs the reference laws only')
        _reference_loop(StagePlant(plant_config), law, reference, on_step, truth, measured, u)
    else:
        plant = StagePlant(plant_config)
        law = compile_law(law)
        if on_step is not None or not isinstance(law, (CompiledPid, CompiledSupervised,
                                                       OpenLoop)):
            # Step by step from Python: a law without a compiled twin (MVSTC on its own)
            # runs as it is, on the compiled plant.
            _reference_loop(plant, law, reference, on_step, truth, measured, u)
        else:
            _compiled_loop(plant, law, reference, steps, truth, measured, u)
    return RunData('simulation', np.arange(steps), truth, measured, reference[:steps], u, ts,
                   {}, steps)


def _reference_loop(plant, law, reference, on_step, truth, measured, u) -> None:
    for k in range(len(u)):
        if on_step is not None:
            on_step(k, law)
        out = plant.outputs()
        truth[k], measured[k] = out.theta_rad, out.measured_rad
        u[k], _, _ = law.update(reference[k + 1], out.measured_rad)
        plant.advance(u[k])


def _compiled_loop(plant, law, reference, steps, truth, measured, u) -> None:
    plant.reserve(steps)
    if isinstance(law, CompiledPid):
        run_pid(steps, reference, law.state, law.gains, law.ts, law.u_limit_v, truth,
                measured, u, plant.state)
    elif isinstance(law, OpenLoop):
        run_open_loop(steps, reference, law.gains, float(law.u_limit_v), truth, measured, u,
                      plant.state)
    else:
        reports = np.zeros((steps, 5))
        done = 0
        while done < steps:
            # The kernel stops after a step where the guard tripped: the hand-over is
            # decided here, as the compiled law's update() does, before the next step.
            start, done = done, run_supervised(done, steps, reference, truth, measured, u,
                                               reports, *law.kernel_arguments(),
                                               plant.state)
            block = reports[start:done]
            for reason, value, *switch in block[(block[:, 0] != 0) | (block[:, 2] != 0)]:
                if switch[0]:
                    law.report_switch(*switch)
                if reason:
                    law.report_fallback(int(reason), float(value))


def simulate_experiment(config, duration_s: Optional[float] = None, compiled: bool = True,
                        on_step=None) -> Tuple[RunData, object]:
    """Run an experiment (:class:`~pos_experiment.experiment.ExperimentConfig`) without ROS:
    the plant, controller and trajectory built from the params files and overrides its nodes
    would load, with its Ts and seed; return (data, law). The same numbers as the nodes bit
    for bit (``test/test_hostile.py``, the circle under a flood): for sweeps, tuning and
    report variants.

    Raises
    ------
    ConfigError
        A node is not one of the suite's plant, controller or trajectory, or a value is bad.
    """
    def values(role, specs, extra=None):
        if role not in config.nodes:
            raise ConfigError(f'experiment {config.name!r}: needs a {role!r} node to run '
                              'without ROS')
        node = config.nodes[role]
        # The orchestrator names each node after its role unless the file names it.
        return params_file_values(list(node.params_files), node.fully_qualified_name, specs,
                                  {**node.parameters, **(extra or {})})

    ts = config.sample_period_s
    plant = plant_config(values('plant', PLANT_PARAMETERS), ts, config.seed)
    controller = values('controller', LAW_PARAMETERS,
                        {'switchable': True} if config.switchable else None)
    law = make_control_law(controller, ts)
    if compiled:
        law = compile_law(law)
    shape = shape_from_parameters(values('trajectory', SHAPE_PARAMETERS))
    data = simulate(plant, law, shape, config.duration_s if duration_s is None else duration_s,
                    on_step=on_step, compiled=compiled)
    return data, law
