"""Compile every numba kernel of the suite into numba's on-disk cache (``make setup``).

The kernels are compiled on first use and cached beside their modules in the install space
(``cache=True``), so neither a node's start nor a test pays the compilation; this runs each
of them once: the plant stepped from Python, the control laws stepped from Python, and the
ROS-free loop for each kind of law, and the real-time loop's. Prints the time it took.

numba checks a cached kernel against its own module's file only: a kernel that inlines
another module's kernel (the loop inlines the plant's and the laws' steps) would survive a
change to that module. So the caches are dropped whenever the installed suite's sources
differ from those they were compiled from (their hash is kept beside the install space).
On two cores or more the two largest groups of kernels compile at once, in two processes
(``--part``): the small kernels they share are compiled first, here, so that each process
only loads those. numba's cache has no lock: if both processes still wrote one kernel's
cache (its index), that kernel's files are dropped and compiled again in a fresh process
(``--part all``); then this one loads every kernel once.
"""

import importlib.util
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from pos_controller.laws import make_control_law
from pos_controller.parameters import PARAMETERS
from pos_controller.open_loop import OpenLoop
from pos_realtime.loop import new_timing, paced_empty, run_paced
from pos_realtime.remote_link import load_kernel
from pos_realtime.remote_stage import warm_clock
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


def _shared(plant, shape) -> None:
    """The kernels both parts may call: the plant, the safety step, the PID's steps, the
    hysteresis, the trajectory's and the real-time loop's small ones."""
    values = dict(PARAMETERS.defaults(), control_law='pid')
    _law_steps(values)
    paced_empty(0, 1, new_timing(), np.zeros(1, dtype=np.int64),
                np.zeros(1, dtype=np.int64), np.zeros(1, dtype=bool))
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


def _law_steps(values) -> None:
    """A law's per-step entries as a node calls them."""
    law = make_control_law(values, TS)
    law.update(np.zeros(2), np.zeros(2))
    law.safe_update(np.zeros(2), np.zeros(2), safety_state(TS, True), np.empty(2))
    estimates = law.estimates()
    if estimates is not None:      # the recording's per-step copy of them
        law.estimates_into(np.empty(len(estimates.parameters)
                                    + len(estimates.covariance_diagonal) + 3))


def _part_a(plant, shape) -> None:
    """MVSTC in the ROS-free loop and in the remote stage's loop; the PID's three loops
    (the parts are split so that each takes about half the time, as measured)."""
    values = dict(PARAMETERS.defaults(), control_law='mvstc')
    simulate(plant, make_control_law(values, TS), shape, 1e-3)
    load_kernel(make_control_law(values, TS), StagePlant(plant).state)
    values = dict(PARAMETERS.defaults(), control_law='pid')
    simulate(plant, make_control_law(values, TS), shape, 1e-3)
    run_paced(SimulatedStage(plant), make_control_law(values, TS), np.zeros((3, 2)), 2,
              pace='max')
    load_kernel(make_control_law(values, TS), StagePlant(plant).state)


def _part_b(plant, shape) -> None:
    """MVSTC in the real-time loop and as a node steps it; the open loop's loop; the remote
    stage's clock."""
    warm_clock(plant)
    values = dict(PARAMETERS.defaults(), control_law='mvstc')
    run_paced(SimulatedStage(plant), make_control_law(values, TS), np.zeros((3, 2)), 2,
              pace='max')
    _law_steps(values)
    simulate(plant, OpenLoop((1.0, 1.0)), shape, 1e-3)


def _everything(plant, shape) -> None:
    _shared(plant, shape)
    _part_a(plant, shape)
    _part_b(plant, shape)


_PARTS = {'a': _part_a, 'b': _part_b}
_RUNS = {**_PARTS, 'all': _everything}


def _recording_saves() -> list:
    """Record the cache index of every kernel this process writes to numba's cache."""
    from numba.core import caching
    saved = []
    original = caching.IndexDataCacheFile.save

    def save(self, key, data):
        saved.append(self._index_path)
        return original(self, key, data)
    caching.IndexDataCacheFile.save = save
    return saved


def _run_part(name: str) -> int:
    saved = _recording_saves()
    start = time.perf_counter()
    _RUNS[name](*_inputs())
    print('\n'.join(sorted(set(saved))))
    print(f'[bootstrap] numba: part {name} {time.perf_counter() - start:.1f} s', file=sys.stderr)
    return 0


def _inputs():
    return plant_config(PLANT_PARAMETERS.defaults(), TS, 0), Ellipse(1e-4, 1e-4, 1.0, 0.0)


def _parts_at_once() -> int:
    """Compile the parts in two processes; drop the caches both wrote; return how many."""
    children = [subprocess.Popen([sys.executable, __file__, '--part', name],
                                 stdout=subprocess.PIPE, text=True) for name in _PARTS]
    outputs = [child.communicate()[0] for child in children]
    for child in children:
        if child.returncode != 0:
            raise SystemExit(f'warm_kernels: part {child.args[-1]!r} failed '
                             f'(exit {child.returncode})')
    written = [{line for line in output.splitlines() if line.endswith('.nbi')}
               for output in outputs]
    both = written[0] & written[1]
    for index in both:                   # the entries may not match their data: redo them
        base = Path(index).name[:-len('.nbi')]
        for stale in [Path(index), *Path(index).parent.glob(f'{base}.*.nbc')]:
            stale.unlink(missing_ok=True)
    return len(both)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ['--part'] and len(argv) == 2 and argv[1] in _RUNS:
        return _run_part(argv[1])
    start = time.perf_counter()
    stamp = _drop_stale_caches()
    plant, shape = _inputs()
    _shared(plant, shape)
    print(f'[bootstrap] numba: shared kernels {time.perf_counter() - start:.1f} s')
    redone = ''
    if len(os.sched_getaffinity(0)) >= 2:           # the CPUs this process may use
        conflicts = _parts_at_once()
        if conflicts:
            # A fresh process: this one holds the shared kernels in memory and would not
            # write their dropped entries again.
            subprocess.run([sys.executable, __file__, '--part', 'all'], check=True,
                           stdout=subprocess.DEVNULL)
            redone = f', {conflicts} written by both parts compiled again'
    for part in _PARTS.values():         # loads what is cached (a check); compiles the rest
        part(plant, shape)
    from pos_common.machine import suite_sources_hash
    stamp.write_text(suite_sources_hash() + '\n')
    print(f'[bootstrap] numba: kernels compiled and cached ({time.perf_counter() - start:.1f} s'
          f'{redone})')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
