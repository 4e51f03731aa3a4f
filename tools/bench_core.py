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

import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable, Dict, List, Tuple

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TS = 1e-4
CORE_LAWS = ('pid', 'mvstc', 'mvstc_loaded')
"""The core factors compared with a base: ``core_rt_factor_<law>``."""
CORE_NAMES = tuple(f'core_rt_factor_{law}' for law in CORE_LAWS)

_ROUND = '''
import json, sys
sys.path.insert(0, 'tools')
import bench_core
NAMES = {names!r}
found = {{}}
class Enough(Exception):
    pass
def figure(name, value, *args, **kwargs):
    found[name] = value
    if all(n in found for n in NAMES):
        raise Enough
try:
    bench_core.core_figures(figure, quick=True)
except Enough:
    pass
print('core-round ' + json.dumps({{n: found.get(n) for n in NAMES}}))
'''
"""One round in a fresh process of the tree in the current directory: that tree's own
tools/bench_core.py, through ``core_figures(figure, quick=...)`` (what tools/bench.py has
always called), stopped once the three core factors are out. Nothing but those names is
assumed of the tree's code, so a base with other modules or another loop is measured the
same way."""

_STARTUP = '''
import time
start = time.perf_counter()
from pos_simulation.simulation import simulate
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
    from pos_simulation.simulation import simulate
    from pos_trajectory.shapes import Ellipse
    start = time.perf_counter()
    # An on_step hook makes the loop step the law from Python.
    simulate(plant, law, Ellipse(600e-6, 600e-6, 1.0, 0.0), duration_s,
             on_step=(lambda k, running: None) if stepped else None)
    return duration_s / (time.perf_counter() - start)


def _loaded_errors(law, plant, seeds):
    from pos_analysis.metrics import tracking_error_stats
    from pos_simulation.simulation import simulate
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


def core_round(command_runner: Callable[[List[str]], str]) -> Dict[str, float]:
    """One round of the three core factors in a fresh process: ``command_runner(argv)``
    runs argv in a tree and returns its stdout. Raises ValueError naming a factor the
    tree's bench_core did not give."""
    stdout = command_runner([sys.executable, '-c', _ROUND.format(names=CORE_NAMES)])
    lines = [line for line in stdout.splitlines() if line.startswith('core-round ')]
    if not lines:
        raise ValueError('its tools/bench_core.py printed no core factors')
    found = json.loads(lines[-1][len('core-round '):])
    missing = [name for name in CORE_NAMES if not isinstance(found.get(name), (int, float))]
    if missing:
        raise ValueError(f'its tools/bench_core.py gives no {missing[0]}')
    return {name: float(found[name]) for name in CORE_NAMES}


def base_first(index: int) -> bool:
    """Whether round ``index`` (from 0) measures the base before the work tree."""
    return index % 2 == 0


def paired_rounds(measure_base: Callable[[], Dict[str, float]],
                  measure_work: Callable[[], Dict[str, float]], rounds: int
                  ) -> List[Tuple[Dict[str, float], Dict[str, float]]]:
    """``rounds`` pairs (base, work), measured back to back, the order alternating (base
    first in rounds 0, 2, ..., the work tree first in 1, 3, ...) so that neither side is
    always the one measured on a machine that has just warmed up or slowed down."""
    pairs = []
    for index in range(rounds):
        if base_first(index):
            base = measure_base()
            work = measure_work()
        else:
            work = measure_work()
            base = measure_base()
        pairs.append((base, work))
    return pairs


def ratios_vs_base(pairs: List[Tuple[Dict[str, float], Dict[str, float]]]
                   ) -> Dict[str, float]:
    """{name: the median over the rounds of work / base} for every name both sides have.

    A ratio is taken within each round, of two figures measured a few seconds apart: this
    VM's speed drifts by tens of per cent over minutes, which cancels in a round's ratio but
    not in the ratio of two medians taken apart."""
    if not pairs:
        raise ValueError('no rounds to compare')
    names = [name for name in pairs[0][0] if all(name in b and name in w for b, w in pairs)]
    return {name: float(np.median([work[name] / base[name] for base, work in pairs]))
            for name in names}


def _run_here(command: List[str]) -> str:
    return subprocess.run(command, cwd=ROOT, env=dict(os.environ), check=True, text=True,
                          capture_output=True, timeout=1800).stdout


def core_factors_vs_base(figure, base_tree: Path, base: str, rounds: int) -> None:
    """Measure the three core factors of the built ``base_tree`` (commit ``base``) and of
    this tree in ``rounds`` alternating paired rounds, each in a fresh process of its own
    tree, after one unrecorded round each (which also compiles the base's kernels into its
    own cache); report each tree's median factor and ``<name>_vs_base``, the median of the
    paired ratios, through ``figure``."""
    from base_tree import run_in_base

    def run_base(command):
        return run_in_base(base_tree, command, capture=True).stdout

    def measure(runner, where):
        try:
            return core_round(runner)
        except ValueError as error:
            raise SystemExit(f'bench: --base {base}: {where}: {error}') from None
    print(f'# core factors: {base} and the work tree, {rounds} paired rounds', flush=True)
    measure(run_base, base)
    measure(_run_here, 'the work tree')
    pairs = paired_rounds(lambda: measure(run_base, base),
                          lambda: measure(_run_here, 'the work tree'), rounds)
    for index, (b, w) in enumerate(pairs):
        first = 'base' if base_first(index) else 'work tree'
        print(f'  round {index + 1}/{rounds} ({first} first), work tree/base: ' + ', '.join(
            f'{name[len("core_rt_factor_"):]} {w[name]:.0f}/{b[name]:.0f}'
            for name in CORE_NAMES), flush=True)
    for name, ratio in ratios_vs_base(pairs).items():
        figure(f'{name}_base', float(np.median([b[name] for b, _ in pairs])), 'x real time',
               f'{base}, median of {rounds} rounds')
        figure(f'{name}_vs_base', ratio, '', f'>= 0.95 (median of {rounds} paired ratios)')

