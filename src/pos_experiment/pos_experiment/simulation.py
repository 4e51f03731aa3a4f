"""The lockstep loop without ROS: plant, control law and reference in one process.

Step k exactly as the nodes do it: the plant shows its measurement of step k, the law
answers with u(k) aiming at r((k+1)·Ts), the plant applies u(k) over [k·Ts, (k+1)·Ts).
The result is a :class:`~pos_analysis.summary.RunData`, so the same metrics apply as to a
recording. For fast, deterministic tests and tuning; experiments run through the nodes.
"""

import numpy as np

from pos_analysis.summary import RunData
from pos_plant_sim.plant import PlantConfig, StagePlant

__all__ = ['simulate']


def simulate(plant_config: PlantConfig, law, shape, duration_s: float,
             on_step=None) -> RunData:
    """Run ``law`` on the plant over ``duration_s`` [s] of reference ``shape``.

    ``on_step(k, law)``, if given, is called before each step (to switch or retune).
    """
    ts = plant_config.sample_period_s
    steps = int(round(duration_s / ts))
    rx, ry = shape.sample(np.arange(steps + 1) * ts)
    reference = np.column_stack([rx, ry])
    plant = StagePlant(plant_config)
    truth = np.empty((steps, 2))
    measured = np.empty((steps, 2))
    u = np.empty((steps, 2))
    for k in range(steps):
        if on_step is not None:
            on_step(k, law)
        out = plant.outputs()
        truth[k], measured[k] = out.theta_rad, out.measured_rad
        u[k], _, _ = law.update(reference[k + 1], out.measured_rad)
        plant.advance(u[k])
    return RunData('simulation', np.arange(steps), truth, measured, reference[:steps], u, ts,
                   {}, steps)
