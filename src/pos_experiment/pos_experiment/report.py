"""``report [--output docs] [--runs DIR] [--only SUBSTRING]``: the reproduction report.

Runs the paper's experiment set through the separate nodes — steps on x and y, staircases of
15 and 5 µrad, the circle (Eq. 38) and the inclined ellipse (Eq. 39) — with the PID and with
MVSTC, on the default stage with each hysteresis model, with and without sensor noise, plus
the loaded stage (antenna mounted from the start, and mounted at t = 2 s). Every number comes
from a run's recording (the orchestrator's summary of its bag). Writes ``results.md`` with
the tables next to the paper's numbers, and ``figures/`` with, for the default stage, the
trajectory and error plots of each run and a PID-vs-MVSTC comparison for circle and ellipse
(the analogues of the paper's Figs. 13–21). Unless ``--no-sweeps``, also the ROS-free
sweeps and the loaded stage from its identified model
(:func:`pos_simulation.from_model.loaded_stage_section`).

Exit status 0 when every run completed, 1 otherwise (the report is still written, with the
failures in it).
"""

import argparse
import sys
import time
from dataclasses import dataclass, replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Dict, Optional

from pos_analysis.report import ReportCase, ReportRun, cell_text, recorded_events, write_report
from pos_simulation.pid_design import paper_gains
from pos_simulation.experiment import ExperimentConfig, load_experiment
from pos_experiment.orchestrator import INTERRUPTED, InterruptSignals, Orchestrator
from pos_simulation.sweeps import ADAPT_EVERYTHING, run_sweeps
from pos_simulation.from_model import loaded_stage_section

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
    one_stage: bool = False       # the default stage only, not every variant of PLANTS
    controller: Optional[dict] = None

    @property
    def section(self) -> ReportCase:
        return ReportCase(self.key, self.title, self.paper)


JUMP = {'step_rise_s': 0.0}
CASES = (
    Case('step_x', 'Step 200 µrad on x (2 ms raised-cosine rise)',
         {'pid': 'step_x_pid', 'mvstc': 'step_x_mvstc'},
         paper='MVSTC settling (3 %) 26 ms on hardware'),
    Case('step_y', 'Step 200 µrad on y (2 ms raised-cosine rise)',
         {'pid': 'step_y_pid', 'mvstc': 'step_y_mvstc'},
         paper='MVSTC settling (3 %) 21 ms on hardware'),
    Case('step_x_jump', 'Step 200 µrad on x, a jump (one sample)',
         {'pid': 'step_x_pid', 'mvstc': 'step_x_mvstc'}, trajectory=JUMP, one_stage=True,
         paper='(the paper does not say whether its steps were shaped)'),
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
         {'pid': 'circle_pid_loaded', 'mvstc': 'circle_mvstc_loaded'}, one_stage=True,
         paper='(not in the paper; FEA: modes at 87 Hz)'),
    Case('load_switch', 'Circle, antenna mounted at t = 2 s, t ∈ [3, 4] s',
         {'pid': 'circle_pid', 'mvstc': 'circle_mvstc_load_switch'}, one_stage=True,
         paper='(not in the paper)'),
    Case('loaded_adaptive', 'Circle, antenna from the start, MVSTC adapting every parameter '
         '(no model switching, as the paper; loose guard), t ∈ [2, 4] s',
         {'mvstc': 'circle_mvstc_loaded'}, one_stage=True, controller=ADAPT_EVERYTHING,
         paper='(not in the paper)'),
    Case('circle_paper_weighting', "Circle, MVSTC with the paper's weighting (μ = 7.5)",
         {'mvstc': 'circle_mvstc'}, one_stage=True,
         controller={'mvstc.weighting': 'paper', 'mvstc.mu': 7.5},
         paper='the static offset λA(1)/(B(1) + λA(1)) ≈ 1 %, about 6 µrad on 600 µrad'),
    Case('circle_implicit', "Circle, MVSTC in the paper's implicit form (Eq. 37, μ = 7.5)",
         {'mvstc': 'circle_mvstc'}, one_stage=True,
         controller={'mvstc.weighting': 'paper', 'mvstc.form': 'implicit',
                     'mvstc.model_switching': False},
         paper='as above'),
    Case('circle_paper_pid', "Circle, PID with the paper's printed gains (× 1e6: V/rad)",
         {'pid': 'circle_pid'}, one_stage=True,
         controller={**paper_gains().parameter_values('x'),
                     **paper_gains().parameter_values('y')},
         paper='P 0.051, I 20.56, D 1e-5, units not stated; unstable on the exact plant'),
    Case('circle_eq30', "Circle, MVSTC started from the paper's printed Eq. 30",
         {'mvstc': 'circle_mvstc'}, one_stage=True,
         controller={'mvstc.initial_model': 'eq30_printed', 'mvstc.model_switching': False},
         paper="Eq. 30's A has a root near 2.92 (see the paper digest)"),
)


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


def _sweeps(output: Path, scheduler: str) -> str:
    """The sweep tables (:mod:`pos_simulation.sweeps`: the specs of ``config/sweeps/`` run
    by the sweep tool, their tables in ``output``), with progress on stderr."""
    begin = time.monotonic()

    def progress(text: str) -> None:
        print(f'[sweeps] {text} ({time.monotonic() - begin:.0f} s)', file=sys.stderr,
              flush=True)

    markdown = run_sweeps(output, progress, scheduler)
    print(f'[sweeps] done in {time.monotonic() - begin:.0f} s', file=sys.stderr, flush=True)
    return markdown


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='report', description=__doc__.splitlines()[0])
    parser.add_argument('--root', default='.', help='project root (holds config/)')
    parser.add_argument('--output', default='docs', help='where results.md and figures/ go')
    parser.add_argument('--runs', default='runs/report', help='where the recordings go')
    parser.add_argument('--only', default='', help='run only cases whose key contains this')
    parser.add_argument('--no-sweeps', action='store_true',
                        help='leave out the sweeps over seeds, mount times and perturbed '
                             'stages (ROS-free, about 3 min)')
    parser.add_argument('--sweep-scheduler', default='local',
                        help="where the sweeps run (sweep's --scheduler: local, "
                             'synchronous, serial or tcp://host:port)')
    args = parser.parse_args(argv)
    root, output = Path(args.root).resolve(), Path(args.output)
    stamp = datetime.now(timezone.utc).strftime('%Y%m%d-%H%M%S')
    runs = Path(args.runs) / stamp
    (output / 'figures').mkdir(parents=True, exist_ok=True)
    plan = [(case, law, plant) for case in CASES if args.only in case.key
            for law in LAWS if law in case.files
            for plant in ([DEFAULT_PLANT] if case.one_stage else PLANTS)]
    runs_done = []
    begin = time.monotonic()
    with InterruptSignals() as interrupts:
        try:
            return _run_plan(plan, root, runs, output, stamp, begin, runs_done, args)
        except KeyboardInterrupt:
            print('report: interrupted; nothing written', file=sys.stderr)
            return interrupts.exit_status


def _run_plan(plan, root, runs, output, stamp, begin, runs_done, args) -> int:
    for index, (case, law, plant) in enumerate(plan, start=1):
        start = time.monotonic()
        label = f'[{index}/{len(plan)}] {case.key} {law} ({plant})'
        print(f'{label} ...', file=sys.stderr, flush=True)
        try:
            config = _configure(root, case, law, PLANTS[plant], runs)
            result = Orchestrator(config, progress=None).run()
            if result.failure == INTERRUPTED:
                raise KeyboardInterrupt
            run = ReportRun(case.section, law, plant, result.summary,
                            result.failure or ('; '.join(f'LOST {t}: {x}'
                                                         for t, x in result.lost.items())),
                            result.ok, result.bag_dir, result.plots,
                            recorded_events(result.bag_dir) if result.summary else [],
                            time.monotonic() - start)
        except Exception as error:  # one broken run must not lose the others
            run = ReportRun(case.section, law, plant, None, str(error),
                            wall_s=time.monotonic() - start)
        runs_done.append(run)
        elapsed = time.monotonic() - begin
        remaining = elapsed / index * (len(plan) - index)
        print(f'{label}: {cell_text(run)}  ({run.wall_s:.0f} s; about '
              f'{remaining / 60:.0f} min left)', file=sys.stderr, flush=True)
    sweeps = '' if args.no_sweeps else _sweeps(runs / 'sweeps', args.sweep_scheduler)
    # The loaded stage from its identified model (issue 29; ROS-free, about a minute).
    loaded = '' if args.no_sweeps else loaded_stage_section(root, runs / 'loaded_model')
    write_report(runs_done, [case.section for case in CASES], output, stamp,
                 time.monotonic() - begin, DEFAULT_PLANT, sweeps + '\n' + loaded)
    print(f'report: wrote {output / "results.md"} ({len(runs_done)} runs; recordings in {runs})')
    return 0 if all(run.complete for run in runs_done) else 1


if __name__ == '__main__':
    raise SystemExit(main())
