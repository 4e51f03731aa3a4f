"""``report [--output docs] [--runs DIR] [--only SUBSTRING]``: the reproduction report.

Runs the paper's experiment set through the separate nodes — steps on x and y, staircases of
15 and 5 µrad, the circle (Eq. 38) and the inclined ellipse (Eq. 39) — with the PID and with
MVSTC, on the default stage with each hysteresis model, with and without sensor noise, plus
the loaded stage (antenna mounted from the start, and mounted at t = 2 s). Every number comes
from a run's recording (the orchestrator's summary of its bag). Writes ``results.md`` with
the tables next to the paper's numbers, and ``figures/`` with, for the default stage, the
trajectory and error plots of each run and a PID-vs-MVSTC comparison for circle and ellipse
(the analogues of the paper's Figs. 13–21).

Exit status 0 when every run completed, 1 otherwise (the report is still written, with the
failures in it).
"""

import argparse
import shutil
import sys
import time
from dataclasses import dataclass, field, replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Dict, List, Optional


from pos_common.units import URAD
from pos_experiment.experiment import ExperimentConfig, load_experiment
from pos_experiment.orchestrator import Orchestrator, RunResult
from pos_experiment.summary import load_run

__all__ = ['main', 'CASES', 'PLANTS']

NOISE_FREE = {'sensor_noise_rms_m': 0.0, 'sensor_quantization_m': 0.0}
PLANTS = {
    'Bouc-Wen, noise': {'hysteresis_model': 'bouc_wen'},
    'Bouc-Wen, noise-free': {'hysteresis_model': 'bouc_wen', **NOISE_FREE},
    'Prandtl-Ishlinskii, noise': {'hysteresis_model': 'prandtl_ishlinskii'},
    'Prandtl-Ishlinskii, noise-free': {'hysteresis_model': 'prandtl_ishlinskii', **NOISE_FREE},
}
DEFAULT_PLANT = 'Bouc-Wen, noise'
LAWS = ('pid', 'mvstc')


@dataclass(frozen=True)
class Case:
    """One experiment of the report: an experiment file per law, and overrides."""

    key: str
    title: str
    files: Dict[str, str]
    trajectory: Optional[dict] = None
    paper: str = ''
    loaded: bool = False
    controller: Optional[dict] = None


CASES = (
    Case('step_x', 'Step 200 µrad on x', {'pid': 'step_x_pid', 'mvstc': 'step_x_mvstc'},
         paper='MVSTC settling (3 %) 26 ms on hardware'),
    Case('step_y', 'Step 200 µrad on y', {'pid': 'step_y_pid', 'mvstc': 'step_y_mvstc'},
         paper='MVSTC settling (3 %) 21 ms on hardware'),
    Case('staircase_15', 'Staircase, 15 µrad stairs',
         {'pid': 'staircase_15urad_pid', 'mvstc': 'staircase_15urad_mvstc'},
         paper='15 µrad resolved on both axes'),
    Case('staircase_5', 'Staircase, 5 µrad stairs',
         {'pid': 'staircase_15urad_pid', 'mvstc': 'staircase_5urad_mvstc'},
         trajectory={'stair_step_urad': 5.0}, paper='(finer than the paper’s test)'),
    Case('circle', 'Circle (Eq. 38), t ∈ [1, 4] s',
         {'pid': 'circle_pid', 'mvstc': 'circle_mvstc'},
         paper='MVSTC < 10 µrad; PID close to 20 µrad'),
    Case('ellipse', 'Inclined ellipse (Eq. 39), t ∈ [1, 4] s',
         {'pid': 'ellipse_pid', 'mvstc': 'ellipse_mvstc'},
         paper='MVSTC < 10 µrad; PID close to 20 µrad'),
    Case('loaded', 'Circle, antenna mounted from the start, t ∈ [2, 4] s',
         {'pid': 'circle_pid_loaded', 'mvstc': 'circle_mvstc_loaded'}, loaded=True,
         paper='(not in the paper; FEA: modes at 87 Hz)'),
    Case('load_switch', 'Circle, antenna mounted at t = 2 s, t ∈ [3, 4] s',
         {'pid': 'circle_pid', 'mvstc': 'circle_mvstc_load_switch'}, loaded=True,
         paper='(not in the paper)'),
    Case('circle_paper_weighting', "Circle, MVSTC with the paper's weighting (μ = 7.5)",
         {'mvstc': 'circle_mvstc'}, loaded=True,
         controller={'mvstc.weighting': 'paper', 'mvstc.mu': 7.5},
         paper='the static offset λA(1)/(B(1) + λA(1)) ≈ 1 %, about 6 µrad on 600 µrad'),
    Case('circle_implicit', "Circle, MVSTC in the paper's implicit form (Eq. 37, μ = 7.5)",
         {'mvstc': 'circle_mvstc'}, loaded=True,
         controller={'mvstc.weighting': 'paper', 'mvstc.form': 'implicit'},
         paper='as above'),
    Case('circle_eq30', "Circle, MVSTC started from the paper's printed Eq. 30",
         {'mvstc': 'circle_mvstc'}, loaded=True,
         controller={'mvstc.initial_model': 'eq30_printed'},
         paper="Eq. 30's A has a root near 2.92 (see the paper digest)"),
)


@dataclass
class Outcome:
    case: Case
    law: str
    plant: str
    result: Optional[RunResult]
    wall_s: float
    error: str = ''
    events: List[str] = field(default_factory=list)


def _events(result: Optional[RunResult]) -> List[str]:
    """'code: text' of every event the run recorded on /pos/events."""
    if result is None or result.summary is None:
        return []
    from pos_experiment.bag import BagReader
    return [f'{item.message.code}: {item.message.text}'
            for item in BagReader(result.bag_dir).messages(['/pos/events'])]


def _configure(root: Path, case: Case, law: str, plant: Dict, runs: Path) -> ExperimentConfig:
    name = case.files[law]
    config = load_experiment(root / 'config' / 'experiments' / f'{name}.yaml',
                             {'output_dir': str(runs), 'name': f'{case.key}_{law}'})
    nodes = dict(config.nodes)
    plant_parameters = {**nodes['plant'].parameters, **plant}
    if case.key == 'load_switch':
        plant_parameters['antenna_load_at_s'] = 2.0
    if case.key == 'load_switch' and law == 'pid':
        config = replace(config, report_window_s=(3.0, 4.0))
    nodes['plant'] = replace(nodes['plant'], parameters=plant_parameters)
    if case.trajectory:
        nodes['trajectory'] = replace(nodes['trajectory'], parameters={
            **nodes['trajectory'].parameters, **case.trajectory})
    if case.controller:
        nodes['controller'] = replace(nodes['controller'], parameters={
            **nodes['controller'].parameters, **case.controller})
    return replace(config, nodes=nodes)


def _cell(outcome: Outcome) -> str:
    """The table entry of one run."""
    if outcome.result is None or outcome.result.summary is None:
        return f'FAILED: {outcome.error}'
    summary = outcome.result.summary
    key = outcome.case.key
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
    if outcome.result.failure:
        text += f' (failed: {outcome.result.failure})'
    if max(errors['x'].max_abs_urad, errors['y'].max_abs_urad) > 1000:
        text += ' (unstable)'
    fallbacks = [e for e in outcome.events if e.startswith('estimator_fallback')]
    if fallbacks:
        text += f' — guard: {fallbacks[0]}'
    return text


def _comparison_figure(outcomes: List[Outcome], path: Path) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    runs = {o.law: load_run(o.result.bag_dir) for o in outcomes
            if o.result is not None and o.result.summary is not None}
    if not runs:
        return
    figure = plt.figure(figsize=(12, 5), layout='constrained')
    grid = figure.add_gridspec(2, 2, width_ratios=(1, 1.6))
    xy = figure.add_subplot(grid[:, 0])
    any_run = next(iter(runs.values()))
    xy.plot(any_run.reference_rad[:, 0] / URAD, any_run.reference_rad[:, 1] / URAD, 'k--',
            lw=1, label='reference')
    for law, data in runs.items():
        xy.plot(data.truth_rad[:, 0] / URAD, data.truth_rad[:, 1] / URAD, lw=0.7,
                label=law.upper())
    xy.set(xlabel='θx [µrad]', ylabel='θy [µrad]', title=outcomes[0].case.title)
    xy.set_aspect('equal', adjustable='datalim')
    xy.legend(fontsize=8)
    for row, axis in enumerate('xy'):
        ax = figure.add_subplot(grid[row, 1])
        for law, data in runs.items():
            inside = data.time_s >= 1.0
            ax.plot(data.time_s[inside],
                    (data.truth_rad[inside, row] - data.reference_rad[inside, row]) / URAD,
                    lw=0.6, label=law.upper())
        ax.set(ylabel=f'e_{axis} [µrad]', title=f'θ{axis} error (true − reference)')
        ax.legend(fontsize=8, loc='upper right')
        ax.grid(alpha=0.3)
    ax.set_xlabel('t [s]')
    figure.savefig(path, dpi=110)
    plt.close(figure)


def _write(outcomes: List[Outcome], output: Path, started: str, total_s: float) -> None:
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
        '`config/controller_pid.yaml` + `config/controller_mvstc.yaml`. Steps for MVSTC are '
        'shaped outside the control law (2 ms raised-cosine rise); PID steps are jumps.',
        '',
    ]
    for case in CASES:
        rows = [o for o in outcomes if o.case is case]
        if not rows:
            continue
        lines += [f'## {case.title}', '', f'Paper: {case.paper}.', '',
                  '| stage | PID | MVSTC |', '| --- | --- | --- |']
        for plant in dict.fromkeys(o.plant for o in rows):
            cells = {o.law: _cell(o) for o in rows if o.plant == plant}
            lines.append(f"| {plant} | {cells.get('pid', '')} | {cells.get('mvstc', '')} |")
        lines.append('')
        for o in rows:
            if o.plant != DEFAULT_PLANT or o.result is None:
                continue
            for plot in o.result.plots:
                target = figures / f'{case.key}_{o.law}_{plot.name}'
                shutil.copyfile(plot, target)
                if plot.name != 'tracking.png' or not case.key.startswith(('step', 'stair')):
                    lines.append(f'![{case.title}, {o.law.upper()}](figures/{target.name})')
        if case.key in ('circle', 'ellipse', 'loaded', 'load_switch'):
            default = [o for o in rows if o.plant == DEFAULT_PLANT]
            target = figures / f'{case.key}_comparison.png'
            _comparison_figure(default, target)
            if target.exists():
                lines.append(f'![{case.title}: PID and MVSTC](figures/{target.name})')
        lines.append('')
    failed = [o for o in outcomes if o.result is None or not o.result.ok]
    lines += ['## Runs', '', f'{len(outcomes)} runs, {len(failed)} not complete.', '']
    for o in failed:
        lines.append(f'- {o.case.key} {o.law} ({o.plant}): '
                     f'{o.error or (o.result.failure if o.result else "")}')
    (output / 'results.md').write_text('\n'.join(lines) + '\n', encoding='utf-8')


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='report', description=__doc__.splitlines()[0])
    parser.add_argument('--root', default='.', help='project root (holds config/)')
    parser.add_argument('--output', default='docs', help='where results.md and figures/ go')
    parser.add_argument('--runs', default='runs/report', help='where the recordings go')
    parser.add_argument('--only', default='', help='run only cases whose key contains this')
    args = parser.parse_args(argv)
    root, output = Path(args.root).resolve(), Path(args.output)
    stamp = datetime.now(timezone.utc).strftime('%Y%m%d-%H%M%S')
    runs = Path(args.runs) / stamp
    (output / 'figures').mkdir(parents=True, exist_ok=True)
    plan = [(case, law, plant) for case in CASES if args.only in case.key
            for law in LAWS if law in case.files
            for plant in ([DEFAULT_PLANT] if case.loaded else PLANTS)]
    outcomes: List[Outcome] = []
    begin = time.monotonic()
    for index, (case, law, plant) in enumerate(plan, start=1):
        start = time.monotonic()
        label = f'[{index}/{len(plan)}] {case.key} {law} ({plant})'
        print(f'{label} ...', file=sys.stderr, flush=True)
        try:
            config = _configure(root, case, law, PLANTS[plant], runs)
            result = Orchestrator(config, progress=None).run()
            outcome = Outcome(case, law, plant, result, time.monotonic() - start,
                              events=_events(result))
        except Exception as error:  # one broken run must not lose the others
            outcome = Outcome(case, law, plant, None, time.monotonic() - start, str(error))
        outcomes.append(outcome)
        elapsed = time.monotonic() - begin
        remaining = elapsed / index * (len(plan) - index)
        print(f'{label}: {_cell(outcome)}  ({outcome.wall_s:.0f} s; about '
              f'{remaining / 60:.0f} min left)', file=sys.stderr, flush=True)
    _write(outcomes, output, stamp, time.monotonic() - begin)
    print(f'report: wrote {output / "results.md"} ({len(outcomes)} runs; recordings in {runs})')
    return 0 if all(o.result is not None and o.result.ok for o in outcomes) else 1


if __name__ == '__main__':
    raise SystemExit(main())
