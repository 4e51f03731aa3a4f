"""The report's sweeps: many seeds, mount times and perturbed stages, without ROS.

Each table is a sweep spec of ``config/sweeps`` run by the sweep tool
(:func:`pos_simulation.sweep.run_sweep`: the experiment files on the ROS-free loop — the
nodes' arithmetic bit for bit, ``test/test_hostile.py`` — on Dask), so that a table gives
the worst case over seeds rather than one draw:

- ``loaded_seeds``: the loaded stage (antenna from the start) over seeds 1–10, both
  hysteresis models, MVSTC as shipped and adapting every parameter;
- ``mount_times``: the antenna mounted at every 0.1 s in [0.5, 2.5] s of the 4 s circle,
  seeds 1–10: the worst error from 0.3 s and from 1 s after the mount;
- ``late_mount``: the antenna mounted after 30 s of the unloaded circle;
- ``uncertainty``: every path's gain, frequency and damping perturbed within ±10 %
  (``model_perturbation_percent``), 20 seeds, MVSTC and the PID, unloaded and loaded.

The runs have the controller's safety step (:mod:`pos_controller.safety`), as the nodes: a
run it stops ends when its ramp is done, counts as "stopped safely" and has no error
figures. :func:`run_sweeps` returns the markdown of these tables; each sweep's table,
figures and record are left in ``output/<spec name>/``.
"""

import math
import os
from pathlib import Path
from typing import Any, Callable, Dict, List, Tuple

import numpy as np
import yaml

from pos_simulation.experiment import package_share
from pos_simulation.sweep import run_sweep
from pos_simulation.sweep_dask import local_cluster
from pos_simulation.sweep_spec import load_spec

__all__ = ['run_sweeps', 'sweep_spec_path', 'REPORT_SWEEPS', 'ADAPT_EVERYTHING',
           'UNSTABLE_URAD']

REPORT_SWEEPS = ('loaded_seeds', 'mount_times', 'late_mount', 'uncertainty')
"""The specs of ``config/sweeps`` whose tables the report shows, in its order."""
MODELS = {'bouc_wen': 'Bouc-Wen', 'prandtl_ishlinskii': 'Prandtl-Ishlinskii'}
UNSTABLE_URAD = 1000.0
"""A max error above this on the 600 µrad circle counts as lost (unstable or held)."""


def sweep_spec_path(name: str) -> Path:
    """``config/sweeps/<name>.yaml`` of the source tree this module is in, else the one
    installed with ``pos_simulation`` (``share/pos_simulation/config/sweeps/``)."""
    for parent in Path(__file__).resolve().parents:
        candidate = parent / 'config' / 'sweeps' / f'{name}.yaml'
        if candidate.is_file():
            return candidate
    return package_share('pos_simulation', f'sweep {name!r}') / 'config' / 'sweeps' / \
        f'{name}.yaml'


def _law_variant(spec: str, label: str) -> Dict[str, Any]:
    document = yaml.safe_load(sweep_spec_path(spec).read_text(encoding='utf-8'))
    values = document['sweep']['grid']['law'][label]
    return {name.split('.', 1)[1]: value for name, value in values.items()}


ADAPT_EVERYTHING = _law_variant('loaded_seeds', 'adapt_everything')
"""MVSTC as the paper: every parameter adapted, no model switching, under the loose guard
it needs (its adaptation to the antenna saturates the input for 0.2–0.5 s in a row); the
controller parameters of ``config/sweeps/loaded_seeds.yaml``'s ``adapt_everything``."""

Rows = List[Dict[str, Any]]


def _summary(rows: Rows, metric: str) -> Tuple[float, float, int, int]:
    """(worst, median of ``metric`` [µrad] over the rows that ran to their end (NaN: none),
    rows with a fallback, lost) of ``rows``; a row stopped safely, failed or lost counts as
    lost, as does one above :data:`UNSTABLE_URAD` or not finite."""
    values = np.array([row[metric] for row in rows if row['status'] in ('ok', 'diverged')],
                      dtype=float)
    fallbacks = sum(row['fallbacks'] > 0 for row in rows)
    lost = int(np.sum(~np.isfinite(values) | (values > UNSTABLE_URAD))) + len(rows) - len(values)
    if not len(values):
        return math.nan, math.nan, fallbacks, lost
    return float(np.nanmax(values)), float(np.nanmedian(values)), fallbacks, lost


def _stopped_note(rows: Rows) -> str:
    stopped = sum(row['status'] == 'stopped_safely' for row in rows)
    failed = sum(row['status'] in ('failed', 'lost') for row in rows)
    notes = ([f'{stopped} stopped safely'] if stopped else []) + (
        [f'{failed} failed or lost'] if failed else [])
    return f' ({", ".join(notes)})' if notes else ''


def _number(value: float) -> str:
    if not np.isfinite(value):
        return 'not finite' if not math.isnan(value) else '-'
    return f'{value:.1f}' if value < 1e4 else f'{value:.2g}'


def _where(rows: Rows, **columns) -> Rows:
    return [row for row in rows if all(row[name] == value for name, value in columns.items())]


def _seeds(rows: Rows) -> str:
    seeds = sorted({row['seed'] for row in rows})
    return f'{seeds[0]}–{seeds[-1]}'


def run_sweeps(output: Path, progress: Callable[[str], None] = lambda text: None,
               scheduler: Any = 'local', workers=None) -> str:
    """The sweep tables as markdown (see the module docstring); the sweeps' tables and
    figures go to ``output/<name>/`` (a re-run there skips the finished cases).
    ``scheduler``: as :func:`~pos_simulation.sweep.run_sweep`'s (by default one local
    cluster of ``workers`` processes, the cores, for the four)."""
    tables = {}
    specs = [load_spec(sweep_spec_path(name)) for name in REPORT_SWEEPS]
    cluster = client = None
    if scheduler == 'local':            # one cluster for the four sweeps
        from distributed import Client
        cluster = local_cluster(workers or os.cpu_count() or 1)
        scheduler = client = Client(cluster)
    try:
        for name, spec in zip(REPORT_SWEEPS, specs, strict=True):
            progress(f'{name}: {len(spec.cases)} cases')
            outcome = run_sweep(spec, Path(output) / name, scheduler, workers, progress=False)
            progress(f'{name}: {outcome.computed} run, {outcome.skipped} already done in '
                     f'{outcome.run_s:.0f} s (start-up {outcome.startup_s:.0f} s)')
            tables[name] = outcome.table.to_pylist()
    finally:
        if cluster is not None:
            client.close()
            cluster.close()
    lines = ['## Sweeps (without ROS, the nodes\' arithmetic)', '',
             'Each table is a sweep spec of `config/sweeps/` run by `sweep` '
             '([sweeps.md](sweeps.md)): the experiment files on the ROS-free loop, which gives '
             'the same numbers as the nodes bit for bit (`test/test_hostile.py`); max |e| is '
             'true tilt minus reference, both axes. "lost": max |e| above '
             f'{UNSTABLE_URAD:g} µrad on the 600 µrad circle, or stopped safely (the '
             'safety step: no error figures; worst and median are of the other runs).', '']
    lines += _loaded(tables['loaded_seeds']) + _mounts(tables['mount_times'])
    lines += _late(tables['late_mount']) + _uncertainty(tables['uncertainty'])
    return '\n'.join(lines) + '\n'


def _loaded(rows: Rows) -> List[str]:
    lines = ['### The loaded stage over seeds', '',
             f'Circle, antenna mounted from the start, t ∈ [2, 4] s, seeds {_seeds(rows)} '
             '(`config/sweeps/loaded_seeds.yaml`).', '',
             '| law | hysteresis | worst | median | model switches | fallbacks |',
             '| --- | --- | --- | --- | --- | --- |']
    for law, label in (('shipped', 'MVSTC (shipped: model switching)'),
                       ('adapt_everything',
                        'MVSTC adapting every parameter (no switching, loose guard)')):
        for model, name in MODELS.items():
            chosen = _where(rows, law=law, **{'plant.hysteresis_model': model})
            worst, median, fallbacks, _ = _summary(chosen, 'max_error_urad')
            switches = sum(row['model_switches'] for row in chosen)
            lines.append(f'| {label} | {name} | {_number(worst)}{_stopped_note(chosen)} | '
                         f'{_number(median)} | {switches} | {fallbacks} |')
    return lines


def _mounts(rows: Rows) -> List[str]:
    mounts = sorted({row['plant.antenna_load_at_s'] for row in rows})
    lines = ['', '### The antenna mounted mid-run', '',
             f'Circle (4 s), antenna mounted at t_m = {mounts[0]}–{mounts[-1]} s every 0.1 s, '
             f'seeds {_seeds(rows)}, shipped MVSTC: the worst max |e| over [t_m + 0.3 s, 4 s] '
             '(goal ≤ 20 µrad) and over [t_m + 1 s, 4 s] (goal ≤ 10 µrad), over the seeds '
             '(`config/sweeps/mount_times.yaml`).', '',
             '| t_m [s] | ' + ' | '.join(f'{name}: from +0.3 s | from +1 s'
                                         for name in MODELS.values()) + ' |',
             '| --- |' + ' --- | --- |' * len(MODELS)]
    overall = {model: [0.0, 0.0] for model in MODELS}
    for mount in mounts:
        cells = []
        for model in MODELS:
            chosen = _where(rows, **{'plant.hysteresis_model': model,
                                     'plant.antenna_load_at_s': mount})
            early = _summary(chosen, 'from_0_3_s_urad')[0]
            late = _summary(chosen, 'from_1_s_urad')[0]
            overall[model] = [max(overall[model][0], early), max(overall[model][1], late)]
            cells += [_number(early) + _stopped_note(chosen), _number(late)]
        lines.append(f'| {mount:.1f} | ' + ' | '.join(cells) + ' |')
    lines.append('| **worst** | ' + ' | '.join(f'**{_number(a)}** | **{_number(b)}**'
                                               for a, b in overall.values()) + ' |')
    return lines


def _late(rows: Rows) -> List[str]:
    lines = ['', '### Mounted late', '',
             'The unloaded circle for 30 s, then the antenna: max |e| over [30.3, 34] s and '
             '[31, 34] s (Bouc-Wen; `config/sweeps/late_mount.yaml`).', '',
             '| seed | from +0.3 s | from +1 s | events |', '| --- | --- | --- | --- |']
    for row in rows:
        if row['status'] == 'stopped_safely':
            cells = f'stopped safely at t = {row["stopped_at_s"]:.4f} s | -'
        elif row['status'] in ('failed', 'lost'):
            cells = f'{row["status"]}: {row["error"]} | -'
        else:
            cells = f'{_number(row["from_0_3_s_urad"])} | {_number(row["from_1_s_urad"])}'
        events = row['events'].replace(',', ', ')
        lines.append(f'| {row["seed"]} | {cells} | {events or "-"} |')
    return lines


def _uncertainty(rows: Rows) -> List[str]:
    lines = ['', '### Model uncertainty', '',
             'Every path\'s DC gain, natural frequency and damping ratio multiplied by a '
             'factor drawn in [0.9, 1.1] (`model_perturbation_percent: 10`, a new draw per '
             f'seed, seeds {_seeds(rows)}); the controllers are the shipped ones, designed on '
             'the nominal Eq. 27. Circle, t ∈ [1, 4] s unloaded, [2, 4] s loaded '
             '(`config/sweeps/uncertainty.yaml`).', '',
             '| stage | law | worst | median | fallbacks | lost |',
             '| --- | --- | --- | --- | --- | --- |']
    for stage, experiments in (('unloaded', {'MVSTC': 'circle_mvstc', 'PID': 'circle_pid'}),
                               ('loaded', {'MVSTC': 'circle_mvstc_loaded',
                                           'PID': 'circle_pid_loaded'})):
        for law, experiment in experiments.items():
            chosen = _where(rows, experiment=experiment)
            worst, median, fallbacks, lost = _summary(chosen, 'max_error_urad')
            lines.append(f'| {stage} | {law} | {_number(worst)} | {_number(median)} | '
                         f'{fallbacks} | {lost} of {len(chosen)}{_stopped_note(chosen)} |')
    return lines
