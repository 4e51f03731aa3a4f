"""The ROS-free loop's figures for ``make bench`` (tools/bench.py calls core_figures).

- ``core_startup_s``: a fresh process importing the loop and running its first step (the
  kernels come from numba's on-disk cache, which ``make setup`` warms);
- ``core_rt_factor_pid``, ``core_rt_factor_mvstc``, ``core_rt_factor_mvstc_loaded``:
  simulated time over wall time of the compiled loop on the default stage (Bouc-Wen, sensor
  noise; the loaded one with the antenna), 4 s of the circle each;
- ``core_rt_factor_mvstc_stepped``: the same law and plant stepped one step at a time from
  Python (what a node pays per step for the law and the plant, without the transport);
- the 4 s loaded circle over seeds: worst and median max error over t ∈ [2, 4] s.
"""

import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TS = 1e-4

_STARTUP = '''
import time
start = time.perf_counter()
from pos_experiment.simulation import simulate
from pos_plant_sim.plant import plant_config_from_file
from pos_controller.laws import make_control_law
from pos_common.param_spec import params_file_values
from pos_controller.parameters import PARAMETERS
from pos_trajectory.shapes import Ellipse
root = {root!r}
values = params_file_values([root + '/config/controller_pid.yaml',
                             root + '/config/controller_mvstc.yaml'], 'controller', PARAMETERS)
plant = plant_config_from_file(root + '/config/plant.yaml', 1e-4, seed=1)
simulate(plant, make_control_law(values, 1e-4), Ellipse(6e-4, 6e-4, 1.0, 0.0), 1e-3)
print(time.perf_counter() - start)
'''


def _startup_s() -> float:
    result = subprocess.run([sys.executable, '-c', _STARTUP.format(root=str(ROOT))],
                            capture_output=True, text=True, timeout=600, check=True)
    return float(result.stdout.strip())


def _setup():
    from pos_common.param_spec import params_file_values
    from pos_controller.laws import make_control_law
    from pos_controller.parameters import PARAMETERS
    from pos_plant_sim.plant import plant_config_from_file

    def law(control_law):
        files = [ROOT / 'config' / 'controller_pid.yaml']
        if control_law == 'mvstc':
            files.append(ROOT / 'config' / 'controller_mvstc.yaml')
        return make_control_law(params_file_values(files, 'controller', PARAMETERS), TS)

    def plant(seed=1, **overrides):
        return plant_config_from_file(ROOT / 'config' / 'plant.yaml', TS, seed=seed,
                                      overrides=overrides)
    return law, plant


def _rt_factor(plant, law, duration_s: float, stepped: bool = False) -> float:
    from pos_experiment.simulation import simulate
    from pos_trajectory.shapes import Ellipse
    start = time.perf_counter()
    # An on_step hook makes the loop step the law from Python.
    simulate(plant, law, Ellipse(600e-6, 600e-6, 1.0, 0.0), duration_s,
             on_step=(lambda k, running: None) if stepped else None)
    return duration_s / (time.perf_counter() - start)


def _loaded_errors(law, plant, seeds):
    from pos_analysis.metrics import tracking_error_stats
    from pos_experiment.simulation import simulate
    from pos_trajectory.shapes import Ellipse
    worst = []
    for seed in seeds:
        data = simulate(plant(seed, antenna_load_at_s=0.0), law('mvstc'),
                        Ellipse(600e-6, 600e-6, 1.0, 0.0), 4.0)
        stats = tracking_error_stats(data.steps, data.truth_rad, data.reference_rad, TS,
                                     (2.0, 4.0))
        worst.append(max(stats['x'].max_abs_urad, stats['y'].max_abs_urad))
    return worst


def core_figures(figure, quick: bool = False) -> None:
    """Measure and print the ROS-free loop's figures through ``figure(name, value, ...)``."""
    figure('core_startup_s', _startup_s(), 's', 'fresh process: imports + cached kernels')
    law, plant = _setup()
    _rt_factor(plant(), law('mvstc'), 0.01)          # this process's first call
    figure('core_rt_factor_pid', _rt_factor(plant(), law('pid'), 4.0), 'x real time',
           '>= 50')
    figure('core_rt_factor_mvstc', _rt_factor(plant(), law('mvstc'), 4.0), 'x real time',
           '>= 50')
    figure('core_rt_factor_mvstc_loaded',
           _rt_factor(plant(antenna_load_at_s=0.0), law('mvstc'), 4.0), 'x real time',
           '>= 50')
    figure('core_rt_factor_mvstc_stepped',
           _rt_factor(plant(), law('mvstc'), 1.0, stepped=True), 'x real time',
           'law and plant stepped from Python')
    seeds = range(1, 3 if quick else 6)
    errors = _loaded_errors(law, plant, seeds)
    figure('loaded_circle_worst_urad', max(errors), 'µrad',
           f'seeds {seeds.start}-{seeds.stop - 1}, t in [2, 4] s')
    figure('loaded_circle_median_urad', float(np.median(errors)), 'µrad')
