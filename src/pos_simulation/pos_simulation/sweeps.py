"""The report's sweeps: many seeds, mount times and perturbed stages, without ROS.

Each run is an experiment file of ``config/experiments`` with overrides, run by
:func:`~pos_simulation.simulation.simulate_experiment` — the nodes' arithmetic bit for bit
(``test/test_hostile.py``) hundreds of times faster — so that a table can give the
worst case over seeds rather than one draw:

- the loaded stage (antenna from the start) over seeds 1–10, both hysteresis models;
- the antenna mounted at every 0.1 s in [0.5, 2.5] s of the 4 s circle, seeds 1–10: the
  worst error from 0.3 s and from 1 s after the mount;
- the antenna mounted after 30 s of the unloaded circle;
- model uncertainty: every path's gain, frequency and damping perturbed within ±10 %
  (``model_perturbation_percent``), 20 seeds, MVSTC and the PID, unloaded and loaded.

The runs have the controller's safety step (:mod:`pos_controller.safety`), as the nodes: a
run it stops ends when its ramp is done, counts as "stopped safely" and has no error
figures.

:func:`run_sweeps` returns the markdown of these tables; ``progress`` is told each run.
"""

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from pos_analysis.metrics import tracking_error_stats
from pos_simulation.experiment import ExperimentConfig, load_experiment
from pos_simulation.simulation import run_experiment

__all__ = ['SweepRun', 'sweep_config', 'run_case', 'run_sweeps', 'MOUNT_TIMES_S',
           'ADAPT_EVERYTHING']

MOUNT_TIMES_S = tuple(round(0.5 + 0.1 * i, 1) for i in range(21))
MODELS = {'Bouc-Wen': 'bouc_wen', 'Prandtl-Ishlinskii': 'prandtl_ishlinskii'}
ADAPT_EVERYTHING = {'mvstc.model_switching': False, 'guard.saturated_steps': 6000,
                    'guard.max_prediction_error_urad': 200.0, 'guard.error_steps': 50}
"""MVSTC as the paper: every parameter adapted, no model switching, under the loose guard
it needs (its adaptation to the antenna saturates the input for 0.2–0.5 s in a row)."""
UNSTABLE_URAD = 1000.0
"""A max error above this on the 600 µrad circle counts as lost (unstable or held)."""


@dataclass(frozen=True)
class SweepRun:
    """One run: the worst max |e| per window [µrad], the events and the law at the end."""

    errors_urad: Tuple[float, ...]
    event_codes: Tuple[str, ...]
    active: str
    stopped_at_s: Optional[float] = None
    """When the safety step stopped the run [s] (None: it ran to its end)."""


def sweep_config(root: Path, experiment: str, seed: int, plant: Optional[Dict] = None,
                 controller: Optional[Dict] = None, duration_s: Optional[float] = None
                 ) -> ExperimentConfig:
    """An experiment file of ``root/config/experiments`` with a seed and overrides."""
    config = load_experiment(root / 'config' / 'experiments' / f'{experiment}.yaml',
                             {'seed': seed})
    nodes = dict(config.nodes)
    for role, values in (('plant', plant), ('controller', controller)):
        if values:
            nodes[role] = replace(nodes[role], parameters={**nodes[role].parameters,
                                                           **values})
    config = replace(config, nodes=nodes)
    if duration_s is not None:
        config = replace(config, duration_s=duration_s)
    return config


def run_case(config: ExperimentConfig, windows: Sequence[Tuple[float, float]]) -> SweepRun:
    """Run ``config`` without ROS; the worst max |e| (both axes) over each window [s] (NaN
    for a run the safety step stopped)."""
    data, law, trip, _ = run_experiment(config)
    if trip is not None:
        codes = tuple(code for code, _ in law.take_events())
        return SweepRun(tuple(math.nan for _ in windows), codes + ('safety_stop',),
                        getattr(law, 'active', 'pid'), trip.time_s)
    errors = []
    for window in windows:
        stats = tracking_error_stats(data.steps, data.truth_rad, data.reference_rad,
                                     data.sample_period_s, window)
        errors.append(max(stats['x'].max_abs_urad, stats['y'].max_abs_urad))
    codes = tuple(code for code, _ in law.take_events())
    return SweepRun(tuple(errors), codes, getattr(law, 'active', 'pid'))


def _summary(runs: List[SweepRun], index: int = 0) -> Tuple[float, float, int, int]:
    """(worst, median max |e| [µrad] of the runs not stopped safely (NaN: none), fallbacks,
    lost) over runs; a run stopped safely counts as lost."""
    values = np.array([run.errors_urad[index] for run in runs if run.stopped_at_s is None])
    fallbacks = sum('estimator_fallback' in run.event_codes for run in runs)
    lost = int(np.sum(~np.isfinite(values) | (values > UNSTABLE_URAD))) + _stopped(runs)
    if not len(values):
        return math.nan, math.nan, fallbacks, lost
    return float(np.nanmax(values)), float(np.nanmedian(values)), fallbacks, lost


def _stopped(runs: List[SweepRun]) -> int:
    return sum(run.stopped_at_s is not None for run in runs)


def _stopped_note(runs: List[SweepRun]) -> str:
    stopped = _stopped(runs)
    return f' ({stopped} stopped safely)' if stopped else ''


def _number(value: float) -> str:
    if not np.isfinite(value):
        return 'not finite' if not math.isnan(value) else '-'
    return f'{value:.1f}' if value < 1e4 else f'{value:.2g}'


def run_sweeps(root: Path, progress: Callable[[str], None] = lambda text: None,
               seeds: Sequence[int] = range(1, 11), robustness_seeds: Sequence[int] = range(1, 21),
               mount_times: Sequence[float] = MOUNT_TIMES_S, late_seeds: Sequence[int] = (1, 2, 3)
               ) -> str:
    """The sweep tables as markdown (see the module docstring)."""
    lines = ['## Sweeps (without ROS, the nodes\' arithmetic)', '',
             'Each row runs an experiment file through `simulate_experiment`, which gives the '
             'same numbers as the nodes bit for bit (`test/test_hostile.py`); max |e| is '
             'true tilt minus reference, both axes. "lost": max |e| above '
             f'{UNSTABLE_URAD:g} µrad on the 600 µrad circle, or stopped safely (the '
             'safety step: no error figures; worst and median are of the other runs).', '']

    lines += ['### The loaded stage over seeds', '',
              f'Circle, antenna mounted from the start, t ∈ [2, 4] s, seeds '
              f'{min(seeds)}–{max(seeds)}.', '',
              '| law | hysteresis | worst | median | model switches | fallbacks |',
              '| --- | --- | --- | --- | --- | --- |']
    for label, controller in (('MVSTC (shipped: model switching)', None),
                              ('MVSTC adapting every parameter (no switching, loose guard)',
                               ADAPT_EVERYTHING)):
        for name, model in MODELS.items():
            runs = []
            for seed in seeds:
                progress(f'loaded {label} {name} seed {seed}')
                runs.append(run_case(sweep_config(root, 'circle_mvstc_loaded', seed,
                                                  {'hysteresis_model': model}, controller),
                                     [(2.0, 4.0)]))
            worst, median, fallbacks, _ = _summary(runs)
            switches = sum(run.event_codes.count('model_switch') for run in runs)
            lines.append(f'| {label} | {name} | {_number(worst)}{_stopped_note(runs)} | '
                         f'{_number(median)} | {switches} | {fallbacks} |')

    lines += ['', '### The antenna mounted mid-run', '',
              f'Circle (4 s), antenna mounted at t_m = {mount_times[0]}–{mount_times[-1]} s '
              f'every 0.1 s, seeds {min(seeds)}–{max(seeds)}, shipped MVSTC: the worst max |e| '
              'over [t_m + 0.3 s, 4 s] (goal ≤ 20 µrad) and over [t_m + 1 s, 4 s] (goal ≤ '
              '10 µrad), over the seeds.', '',
              '| t_m [s] | ' + ' | '.join(f'{name}: from +0.3 s | from +1 s'
                                          for name in MODELS) + ' |',
              '| --- |' + ' --- | --- |' * len(MODELS)]
    overall = {name: [0.0, 0.0] for name in MODELS}
    for mount in mount_times:
        cells = []
        for name, model in MODELS.items():
            runs = []
            for seed in seeds:
                progress(f'mount at {mount} s {name} seed {seed}')
                windows = [(mount + 0.3, 4.0), (mount + 1.0, 4.0)]
                runs.append(run_case(sweep_config(
                    root, 'circle_mvstc_load_switch', seed,
                    {'hysteresis_model': model, 'antenna_load_at_s': mount}), windows))
            early, late = _summary(runs, 0)[0], _summary(runs, 1)[0]
            overall[name] = [max(overall[name][0], early), max(overall[name][1], late)]
            cells += [_number(early) + _stopped_note(runs), _number(late)]
        lines.append(f'| {mount:.1f} | ' + ' | '.join(cells) + ' |')
    lines.append('| **worst** | ' + ' | '.join(f'**{_number(a)}** | **{_number(b)}**'
                                               for a, b in overall.values()) + ' |')

    lines += ['', '### Mounted late', '',
              'The unloaded circle for 30 s, then the antenna: max |e| over [30.3, 34] s and '
              '[31, 34] s (Bouc-Wen).', '', '| seed | from +0.3 s | from +1 s | events |',
              '| --- | --- | --- | --- |']
    for seed in late_seeds:
        progress(f'late mount seed {seed}')
        run = run_case(sweep_config(root, 'circle_mvstc_load_switch', seed,
                                    {'antenna_load_at_s': 30.0}, duration_s=34.0),
                       [(30.3, 34.0), (31.0, 34.0)])
        if run.stopped_at_s is not None:
            cells = f'stopped safely at t = {run.stopped_at_s:.4f} s | -'
        else:
            cells = f'{_number(run.errors_urad[0])} | {_number(run.errors_urad[1])}'
        lines.append(f'| {seed} | {cells} | {", ".join(run.event_codes) or "-"} |')

    lines += ['', '### Model uncertainty', '',
              'Every path\'s DC gain, natural frequency and damping ratio multiplied by a '
              'factor drawn in [0.9, 1.1] (`model_perturbation_percent: 10`, a new draw per '
              f'seed, seeds {min(robustness_seeds)}–{max(robustness_seeds)}); the controllers '
              'are the shipped ones, designed on the nominal Eq. 27. Circle, t ∈ [1, 4] s '
              'unloaded, [2, 4] s loaded.', '',
              '| stage | law | worst | median | fallbacks | lost |',
              '| --- | --- | --- | --- | --- | --- |']
    for stage, experiments, window in (
            ('unloaded', {'MVSTC': 'circle_mvstc', 'PID': 'circle_pid'}, (1.0, 4.0)),
            ('loaded', {'MVSTC': 'circle_mvstc_loaded', 'PID': 'circle_pid_loaded'},
             (2.0, 4.0))):
        for law, experiment in experiments.items():
            runs = []
            for seed in robustness_seeds:
                progress(f'perturbed {stage} {law} seed {seed}')
                runs.append(run_case(sweep_config(root, experiment, seed,
                                                  {'model_perturbation_percent': 10.0}),
                                     [window]))
            worst, median, fallbacks, lost = _summary(runs)
            lines.append(f'| {stage} | {law} | {_number(worst)} | {_number(median)} | '
                         f'{fallbacks} | {lost} of {len(runs)}{_stopped_note(runs)} |')
    return '\n'.join(lines) + '\n'
