"""Compile every numba kernel of the suite into numba's on-disk cache (``make setup``).

The kernels are compiled on first use and cached beside their modules in the install space
(``cache=True``), so neither a node's start nor a test pays the compilation; this runs each
of them once: the plant stepped from Python, the control laws stepped from Python, and the
ROS-free loop for each kind of law, and the real-time loop's. Prints the time it took.

numba checks a cached kernel against its own module's file only: a kernel that inlines
another module's kernel (the loop inlines the plant's and the laws' steps) would survive a
change to that module. So the caches are dropped whenever the installed suite's sources
differ from those they were compiled from (their hash is kept beside the install space).
"""

import importlib.util
import time
from pathlib import Path

import numpy as np

from pos_controller.laws import make_control_law
from pos_controller.parameters import PARAMETERS
from pos_controller.open_loop import OpenLoop
from pos_realtime.loop import paced_empty, run_paced
from pos_realtime.remote_link import load_kernel
from pos_realtime.seam import SimulatedStage
from pos_controller.safety import safety_state, safety_step, trip
from pos_simulation.simulation import simulate
from pos_plant_sim.parameters import PARAMETERS as PLANT_PARAMETERS
from pos_plant_sim.hysteresis import hysteresis_response
from pos_plant_sim.kernels import bouc_wen_state
from pos_plant_sim.plant import StagePlant, plant_config
from pos_trajectory.parameters import PARAMETERS as TRAJECTORY_PARAMETERS, shape_from_parameters
from pos_trajectory.shapes import COMPILED_FROM_ELEMENTS, Ellipse

TS = 1e-4


def _drop_stale_caches() -> Path:
    """Delete every numba cache file of the suite's packages unless the sources' hash
    matches the one the caches were made from; return the stamp file to write after."""
    from pos_common.machine import SUITE_PACKAGES, suite_sources_hash
    directories = []
    for package in SUITE_PACKAGES:
        spec = importlib.util.find_spec(package)
        if spec is not None and spec.submodule_search_locations:
            directories.append(Path(list(spec.submodule_search_locations)[0]))
    # install/<package>/lib/pythonX.Y/site-packages/<package>: the stamp sits in install/
    stamp = directories[0].parents[4] / '.numba_sources_hash'
    if not stamp.exists() or stamp.read_text().strip() != suite_sources_hash():
        for directory in directories:
            for cached in [*directory.glob('__pycache__/*.nbi'),
                           *directory.glob('__pycache__/*.nbc')]:
                cached.unlink()
    return stamp


def main() -> int:
    start = time.perf_counter()
    stamp = _drop_stale_caches()
    plant = plant_config(PLANT_PARAMETERS.defaults(), TS, 0)
    shape = Ellipse(1e-4, 1e-4, 1.0, 0.0)
    for control_law in ('pid', 'mvstc'):
        values = dict(PARAMETERS.defaults(), control_law=control_law)
        simulate(plant, make_control_law(values, TS), shape, 1e-3)
        run_paced(SimulatedStage(plant), make_control_law(values, TS), np.zeros((3, 2)), 2,
                  pace='max')            # the real-time loop's kernels
        load_kernel(make_control_law(values, TS), StagePlant(plant).state)   # remote stage's
        law = make_control_law(values, TS)
        law.update(np.zeros(2), np.zeros(2))
        law.safe_update(np.zeros(2), np.zeros(2), safety_state(TS, True), np.empty(2))
        estimates = law.estimates()
        if estimates is not None:      # the recording's per-step copy of them
            law.estimates_into(np.empty(len(estimates.parameters)
                                        + len(estimates.covariance_diagonal) + 3))
    simulate(plant, OpenLoop((1.0, 1.0)), shape, 1e-3)
    paced_empty(0, 1, np.array([0, 0, 0]), np.zeros(1, dtype=np.int64), np.zeros(1, dtype=bool))
    safety = safety_state(TS, True)       # the open loop's per-step call in a node
    safety_step(np.zeros(2), np.zeros(2), safety, np.empty(2))
    trip(safety, 0, 0)
    stage = StagePlant(plant)            # the node's per-step call, and simulate()'s loop
    stage.advance((0.0, 0.0))
    stage.simulate(np.zeros((2, 2)))
    hysteresis_response(stage.hysteresis, np.zeros(2))     # what a calibration runs
    bouc_wen_state(0.0, 0.1, 0.5, 1.0, 0.5)                # what the tests check alone
    chirp = {spec.name: spec.default for spec in TRAJECTORY_PARAMETERS}   # sin, cos and pow
    shape_from_parameters(dict(chirp, shape='chirp', smooth_start_s=0.1)).sample(
        np.zeros(COMPILED_FROM_ELEMENTS))                   # long: the compiled loops
    from pos_common.machine import suite_sources_hash
    stamp.write_text(suite_sources_hash() + '\n')
    print(f'[bootstrap] numba: kernels compiled and cached ({time.perf_counter() - start:.1f} s)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
