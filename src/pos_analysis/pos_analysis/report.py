"""The reproduction report's document (ROS-free): tables and figures from recorded runs.

:func:`write_report` writes ``results.md`` (a one-table verdict, then one table per case, PID
beside MVSTC, one row per stage variant) and ``figures/`` (each run's plots on the default
stage, and a PID-vs-MVSTC comparison for the steps, the circle, the ellipse and the loaded
cases) from the runs' summaries and recordings. Running the cases is
:mod:`pos_experiment.report`'s job.
"""

import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import List, Optional, Sequence, Tuple

import numpy as np

from pos_analysis.summary import RunSummary, analyse_recording
from pos_recording.bag import BagReader
from pos_stage_model.units import URAD

__all__ = ['ReportCase', 'ReportRun', 'cell_text', 'recorded_events', 'write_report']

COMPARED_CASES = ('step_x', 'step_y', 'step_x_jump', 'circle', 'ellipse', 'loaded',
                  'load_switch')
"""Cases that get a PID-vs-MVSTC comparison figure."""


@dataclass(frozen=True)
class ReportCase:
    """A section of the report: its key (file names), title and the paper's number."""

    key: str
    title: str
    paper: str = ''


@dataclass
class ReportRun:
    """One run of the report: which case, law and stage, and what it gave.

    ``summary`` is None when the run produced no recording to summarise; ``failure`` then
    says why. ``complete`` is True when the run finished and its recording lost nothing.
    """

    case: ReportCase
    law: str
    plant: str
    summary: Optional[RunSummary]
    failure: str = ''
    complete: bool = False
    bag_dir: Optional[Path] = None
    plots: List[Path] = field(default_factory=list)
    events: List[str] = field(default_factory=list)
    wall_s: float = 0.0


def recorded_events(bag_dir) -> List[str]:
    """'code: text' of every event a recording holds on /pos/events."""
    return [f'{item.message.code}: {item.message.text}'
            for item in BagReader(bag_dir).messages(['/pos/events'])]


def cell_text(run: ReportRun) -> str:
    """The table entry of one run."""
    if run.summary is None:
        return f'FAILED: {run.failure}'
    summary = run.summary
    key = run.case.key
    if key.startswith('step'):
        (step,) = summary.step_metrics or [None]
        if step is None:
            return 'no step found'
        return (f'{step.settling_time_s * 1e3:.1f} ms, {step.overshoot_percent:.1f} % '
                f'(cross {step.cross_axis_peak_urad:.1f} µrad)')
    if key.startswith('staircase'):
        parts = []
        for s in summary.staircases:
            worst = max(abs(st.rise_urad - s.step_urad) for st in s.stairs[1:])
            parts.append(f"{s.axis} {'resolved' if s.resolved else 'NOT resolved'} "
                         f'(worst rise error {worst:.2f} µrad)')
        return '; '.join(parts)
    errors = summary.errors
    text = f"{errors['x'].max_abs_urad:.2f} / {errors['y'].max_abs_urad:.2f}"
    if run.failure:
        text += f' (failed: {run.failure})'
    if max(errors['x'].max_abs_urad, errors['y'].max_abs_urad) > 1000:
        text += ' (unstable)'
    switches = [e for e in run.events if e.startswith('model_switch')]
    if switches:
        text += f" ({len(switches)} model switch{'es' if len(switches) > 1 else ''})"
    fallbacks = [e for e in run.events if e.startswith('estimator_fallback')]
    if fallbacks:
        text += f' — guard: {fallbacks[0]}'
    return text


def _figure_of_merit(run: ReportRun) -> Optional[Tuple[float, str]]:
    """(the number the comparison ranks by — smaller is better —, its text), or None."""
    summary = run.summary
    if summary is None:
        return None
    if run.case.key.startswith('step'):
        (step,) = summary.step_metrics or [None]
        if step is None or step.settling_time_s != step.settling_time_s:
            return None
        return (step.settling_time_s, f'{step.settling_time_s * 1e3:.1f} ms settling, '
                                      f'{step.overshoot_percent:.1f} % overshoot')
    if run.case.key.startswith('staircase'):
        worst = max(abs(st.rise_urad - s.step_urad) for s in summary.staircases
                    for st in s.stairs[1:])
        resolved = all(s.resolved for s in summary.staircases)
        return (worst if resolved else float('inf'),
                f"{'resolved' if resolved else 'NOT resolved'}, worst rise error "
                f'{worst:.2f} µrad')
    worst = max(summary.errors['x'].max_abs_urad, summary.errors['y'].max_abs_urad)
    return (worst, f'{worst:.2f} µrad' + (' (unstable)' if worst > 1000 else ''))


def _verdict_lines(runs: Sequence[ReportRun], cases: Sequence[ReportCase],
                   default_plant: str) -> List[str]:
    """The comparison in one table: each case on the default stage, which law does better
    and by how much (the number each section's table details)."""
    lines = ['## PID against MVSTC, in brief', '',
             f'{default_plant}; the smaller number is better (settling time for steps, worst '
             'stair rise error for staircases, max |e| on either axis otherwise). "≈" when '
             'the two are within 10 %.', '',
             '| case | PID | MVSTC | better |', '| --- | --- | --- | --- |']
    for case in cases:
        pair = {r.law: r for r in runs if r.case.key == case.key and r.plant == default_plant}
        if set(pair) != {'pid', 'mvstc'}:
            continue
        merits = {law: _figure_of_merit(run) for law, run in pair.items()}
        if merits['pid'] is None or merits['mvstc'] is None:
            verdict = 'no comparison (a run failed)'
        else:
            pid, mvstc = merits['pid'][0], merits['mvstc'][0]
            if abs(pid - mvstc) <= 0.1 * max(pid, mvstc):
                verdict = '≈'
            elif pid < mvstc:
                verdict = f'PID ({mvstc / pid:.1f}× smaller)' if pid > 0 else 'PID'
            else:
                verdict = f'MVSTC ({pid / mvstc:.1f}× smaller)' if mvstc > 0 else 'MVSTC'
        texts = {law: merits[law][1] if merits[law] else cell_text(pair[law])
                 for law in pair}
        lines.append(f"| {case.title} | {texts['pid']} | {texts['mvstc']} | {verdict} |")
    return lines + ['']


def _comparison_figure(compared: Sequence[ReportRun], path: Path) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from pos_analysis.plots import draw_band, draw_cells
    # Each run's recording read again in blocks (pos_analysis.summary.analyse_recording):
    # its traces, and the whole record where a whole-record metric (the steps') kept it.
    traces = {r.law: analyse_recording(r.bag_dir, r.summary.window_s, r.summary.metrics)[1]
              for r in compared if r.summary is not None and r.bag_dir is not None}
    if not traces:
        return
    if compared[0].case.key.startswith('step'):
        runs = {law: t.data for law, t in traces.items() if t.data is not None}
        if runs:
            _step_comparison(runs, compared[0].case.title, path, plt)
        return
    figure = plt.figure(figsize=(12, 5), layout='constrained')
    grid = figure.add_gridspec(2, 2, width_ratios=(1, 1.6))
    xy = figure.add_subplot(grid[:, 0])
    any_run = next(iter(traces.values()))
    handles = [draw_cells(xy, any_run.paths['reference_rad'], URAD, 'k', 'reference')[1]]
    for index, (law, run) in enumerate(traces.items()):
        handles.append(draw_cells(xy, run.paths['truth_rad'], URAD, f'C{index}',
                                  law.upper())[1])
    xy.set(xlabel='θx [µrad]', ylabel='θy [µrad]', title=compared[0].case.title)
    xy.legend(handles=[h for h in handles if h is not None], fontsize=8)
    for row, axis in enumerate('xy'):
        ax = figure.add_subplot(grid[row, 1])
        for index, (law, run) in enumerate(traces.items()):
            t, low, high = run.channel('error_rad')
            inside = t >= 1.0
            draw_band(ax, t[inside], low[inside, row], high[inside, row], URAD, lw=0.6,
                      color=f'C{index}', label=law.upper(), alpha=0.7)
        ax.set(ylabel=f'e_{axis} [µrad]', title=f'θ{axis} error (true − reference)')
        ax.legend(fontsize=8, loc='upper right')
        ax.grid(alpha=0.3)
    ax.set_xlabel('t [s]')
    steps = any_run.signals.steps_per_column
    figure.suptitle('errors drawn: every sample' if steps == 1 else
                    f'errors drawn: min-max of each {steps} steps; the trajectory: the cells '
                    'a sample fell in', fontsize=8)
    figure.savefig(path, dpi=110)
    plt.close(figure)


def _step_comparison(runs, title: str, path: Path, plt) -> None:
    """The stepping axis of each law, and the reference, from 2 ms before the step to 30 ms
    after it; the other axis's error below (the cross-axis response)."""
    any_run = next(iter(runs.values()))
    moving = np.flatnonzero(np.any(np.diff(any_run.reference_rad, axis=0) != 0, axis=1))
    if moving.size == 0:
        return
    axis = int(np.argmax(np.ptp(any_run.reference_rad, axis=0)))
    start = any_run.time_s[moving[0] + 1]
    figure, (top, bottom) = plt.subplots(2, 1, figsize=(9, 6), sharex=True,
                                         layout='constrained', height_ratios=(2, 1))
    for law, data in runs.items():
        inside = (data.time_s >= start - 0.002) & (data.time_s <= start + 0.03)
        t_ms = (data.time_s[inside] - start) * 1e3
        if law == next(iter(runs)):
            top.plot(t_ms, data.reference_rad[inside, axis] / URAD, 'k--', lw=1,
                     label='reference')
        top.plot(t_ms, data.truth_rad[inside, axis] / URAD, lw=1, label=law.upper())
        other = 1 - axis
        bottom.plot(t_ms, (data.truth_rad[inside, other] - data.reference_rad[inside, other])
                    / URAD, lw=0.8, label=law.upper())
    top.set(ylabel=f"θ{'xy'[axis]} [µrad]", title=title)
    top.legend(fontsize=8)
    top.grid(alpha=0.3)
    bottom.set(xlabel='t − step time [ms]', ylabel=f"e_{'xy'[1 - axis]} [µrad]",
               title='cross-axis error')
    bottom.legend(fontsize=8)
    bottom.grid(alpha=0.3)
    figure.savefig(path, dpi=110)
    plt.close(figure)


def write_report(runs: Sequence[ReportRun], cases: Sequence[ReportCase], output: Path,
                 started: str, total_s: float, default_plant: str,
                 extra_markdown: str = '') -> None:
    """Write ``output/results.md`` and ``output/figures/`` (see module docstring);
    ``extra_markdown`` (the sweeps) goes before the list of runs."""
    figures = output / 'figures'
    lines = [
        '# Reproduction report: Shao et al. 2020 in simulation',
        '',
        f'Generated by `make report` ({started}, {total_s / 60:.0f} min). Every run goes '
        'through the separate nodes (plant, controller, trajectory, recorder) in lockstep at '
        '10 kHz; every number is computed from the run\'s MCAP recording. Errors are true '
        'tilt − reference, max |e| on x / y in µrad, over the window each row states.',
        '',
        'Stage: exact Eq. 27 dynamics (ZOH), u ∈ [−5, +5] V, 13 % PZT hysteresis at full '
        'stroke (`hysteresis_model` as the column says), sensors with 0.71 µrad rms tilt noise '
        '(or none). Controllers: the shipped files, the same for every case — PID '
        '`config/controller_pid.yaml` (tuning: `tools/tune_pid.py`), MVSTC '
        '`config/controller_pid.yaml` + `config/controller_mvstc.yaml` (with model switching '
        'to the loaded stage\'s candidate model and the observer polynomial there; the paper\'s '
        'adapt-everything MVSTC is a row of its own). The PID is the '
        'largest loop gain at 1 Hz under Ms ≤ 2 and a stable loop (|L(1 Hz)| ≈ 800, '
        '`make tune-pid`): a baseline worth beating. Steps are shaped outside the control law '
        '(2 ms raised-cosine rise) for both laws, except where a section says it is a jump.',
        '',
    ]
    lines += _verdict_lines(runs, cases, default_plant)
    for case in cases:
        rows = [r for r in runs if r.case.key == case.key]
        if not rows:
            continue
        lines += [f'## {case.title}', '', f'Paper: {case.paper}.', '',
                  '| stage | PID | MVSTC |', '| --- | --- | --- |']
        for plant in dict.fromkeys(o.plant for o in rows):
            cells = {r.law: cell_text(r) for r in rows if r.plant == plant}
            lines.append(f"| {plant} | {cells.get('pid', '')} | {cells.get('mvstc', '')} |")
        lines.append('')
        for r in rows:
            if r.plant != default_plant:
                continue
            for plot in r.plots:
                target = figures / f'{case.key}_{r.law}_{plot.name}'
                shutil.copyfile(plot, target)
                if plot.name != 'tracking.png' or not case.key.startswith(('step', 'stair')):
                    lines.append(f'![{case.title}, {r.law.upper()}](figures/{target.name})')
        if case.key in COMPARED_CASES:
            default = [r for r in rows if r.plant == default_plant]
            target = figures / f'{case.key}_comparison.png'
            _comparison_figure(default, target)
            if target.exists():
                lines.append(f'![{case.title}: PID and MVSTC](figures/{target.name})')
        lines.append('')
    if extra_markdown:
        lines += [extra_markdown, '']
    failed = [r for r in runs if not r.complete]
    lines += ['## Runs', '', f'{len(runs)} runs, {len(failed)} not complete.', '']
    for r in failed:
        lines.append(f'- {r.case.key} {r.law} ({r.plant}): {r.failure}')
    (output / 'results.md').write_text('\n'.join(lines) + '\n', encoding='utf-8')
