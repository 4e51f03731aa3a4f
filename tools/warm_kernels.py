"""Compile every numba kernel of the suite into numba's on-disk cache (``make setup``).

The kernels are compiled on first use and cached beside their modules in the install space
(``cache=True``), so neither a node's start nor a test pays the compilation; this runs each
of them once: the plant stepped from Python, the control laws stepped from Python, and the
ROS-free loop for each kind of law. Prints the time it took.
"""

import time

import numpy as np

from pos_controller.laws import make_control_law
from pos_controller.parameters import PARAMETERS
from pos_controller.open_loop import OpenLoop
from pos_simulation.simulation import simulate
from pos_plant_sim.parameters import PARAMETERS as PLANT_PARAMETERS
from pos_plant_sim.plant import StagePlant, plant_config
from pos_trajectory.shapes import Ellipse

TS = 1e-4


def main() -> int:
    start = time.perf_counter()
    plant = plant_config(PLANT_PARAMETERS.defaults(), TS, 0)
    shape = Ellipse(1e-4, 1e-4, 1.0, 0.0)
    for control_law in ('pid', 'mvstc'):
        values = dict(PARAMETERS.defaults(), control_law=control_law)
        simulate(plant, make_control_law(values, TS), shape, 1e-3)
        law = make_control_law(values, TS)
        law.update(np.zeros(2), np.zeros(2))
        estimates = law.estimates()
        if estimates is not None:      # the recording's per-step copy of them
            law.estimates_into(np.empty(len(estimates.parameters)
                                        + len(estimates.covariance_diagonal) + 3))
    simulate(plant, OpenLoop((1.0, 1.0)), shape, 1e-3)
    stage = StagePlant(plant)            # the node's per-step call, and simulate()'s loop
    stage.advance((0.0, 0.0))
    stage.simulate(np.zeros((2, 2)))
    print(f'[bootstrap] numba: kernels compiled and cached ({time.perf_counter() - start:.1f} s)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
