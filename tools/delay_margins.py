"""Delay margins of the shipped closed-loop experiments: ``make delay-margins``.

    python tools/delay_margins.py                      # the shipped experiments' margins
    python tools/delay_margins.py --rho 1 3 10 30 100 300 1000 [--plot FILE.png]
                                                       # MVSTC's ρ against margin and error

Each experiment runs without ROS (``pos_simulation.simulation.run_experiment``); the law as
it stands at the end — the PID's gains, or MVSTC frozen at its converged model
(``pos_simulation.delay_margin.frozen_mvstc_controller``) — is closed around the stage model
of that moment (Eq. 27, or the loaded stage once the antenna is mounted) and its delay margin
computed (``delay_margin_s``: the smallest extra drive delay at which the discrete loop is not
stable). Prints one markdown row per experiment. About ten seconds.

``--rho``: MVSTC's trade-off, for circle_mvstc (unloaded) and circle_mvstc_loaded (the
antenna from the start; MVSTC switches to its loaded model), each ρ (``mvstc.rho``; the
loaded stage's effective ρ is ρ (‖B0‖ / ‖B0 initial‖)^γ) against the delay margin and the
largest circle error over the experiment's window; with ``--plot`` a figure of both.
"""

import argparse
import dataclasses
import math
import sys
from pathlib import Path

import numpy as np

from pos_common.param_spec import params_file_values
from pos_controller.pid import IndependentPid
from pos_plant_sim.parameters import PARAMETERS
from pos_plant_sim.plant import plant_config
from pos_simulation.delay_margin import delay_margin_s, frozen_mvstc_controller
from pos_simulation.experiment import load_experiment
from pos_simulation.pid_design import pid_controller
from pos_simulation.simulation import run_experiment
from pos_stage_model.model import eq27_model, loaded_model

ROOT = Path(__file__).resolve().parents[1]
EXPERIMENTS = ('circle_pid', 'circle_mvstc', 'circle_mvstc_loaded', 'circle_mvstc_load_switch',
               'ellipse_pid', 'ellipse_mvstc')


def _with_controller(config, **parameters):
    """``config`` with the controller's parameters overridden."""
    nodes = dict(config.nodes)
    node = nodes['controller']
    nodes['controller'] = dataclasses.replace(node, parameters={**node.parameters,
                                                                **parameters})
    return dataclasses.replace(config, nodes=nodes)


def _analysed(config):
    """(run, controller, which law, stage model, loaded) of an experiment run without ROS;
    controller None if MVSTC's guard had fallen back."""
    run = run_experiment(config)
    ts = config.sample_period_s
    law = run.law
    stage_config = plant_config(_plant_values(config), ts, config.seed)
    loaded = stage_config.load_step <= int(round(config.duration_s / ts))
    model = (loaded_model(eq27_model(), stage_config.antenna.loaded_frequency_hz) if loaded
             else eq27_model())
    if isinstance(law, IndependentPid):
        return run, pid_controller(*law.gains, ts), 'PID', model, loaded
    if law.state.counts[0]['fallen_back'] or not law.state.counts[0]['selected_mvstc']:
        return run, None, 'MVSTC (the guard had fallen back)', model, loaded
    return run, frozen_mvstc_controller(law, ts), 'MVSTC frozen at its last model', model, loaded


def _margin_s(controller, config, model) -> float:
    if controller is None:
        return float('nan')
    return delay_margin_s(controller, config.sample_period_s, max_delay_s=1e-3,
                          resolution_s=1e-6, model=model).margin_s


def _text(margin_s: float, ts: float) -> str:
    if math.isnan(margin_s):
        return 'not analysed'
    if math.isinf(margin_s):
        return 'beyond 1 ms'
    return f'{margin_s * 1e6:.1f} µs ({margin_s / ts:.2f} periods)'


def margin_row(name: str) -> str:
    config = load_experiment(ROOT / 'config/experiments' / f'{name}.yaml')
    _, controller, which, model, loaded = _analysed(config)
    margin = _text(_margin_s(controller, config, model), config.sample_period_s)
    return f"| {name} | {which} | {'loaded' if loaded else 'unloaded'} | {margin} |"


def rho_rows(rhos, plot=None) -> None:
    """MVSTC's ρ against its delay margin and the circle's largest error (module docstring)."""
    print('| experiment | ρ | delay margin | largest circle error over the window (x, y) µrad |')
    print('| --- | --- | --- | --- |')
    curves = {}
    for name in ('circle_mvstc', 'circle_mvstc_loaded'):
        base = load_experiment(ROOT / 'config/experiments' / f'{name}.yaml')
        for rho in rhos:
            config = _with_controller(base, **{'mvstc.rho': rho})
            run, controller, _, model, _ = _analysed(config)
            margin = _margin_s(controller, config, model)
            time_s = run.data.steps * config.sample_period_s
            window = ((time_s >= config.report_window_s[0])
                      & (time_s <= config.report_window_s[1]))
            if run.trip is not None or not window.any():
                print(f'| {name} | {rho:g} | {_text(margin, config.sample_period_s)} | '
                      f'stopped safely at t = {time_s[-1]:.4f} s |', flush=True)
                continue
            error = np.max(np.abs(run.data.truth_rad - run.data.reference_rad)[window],
                           axis=0) * 1e6
            curves.setdefault(name, []).append((rho, margin, float(np.max(error))))
            print(f'| {name} | {rho:g} | {_text(margin, config.sample_period_s)} | '
                  f'{error[0]:.2f}, {error[1]:.2f} |', flush=True)
    if plot:
        _plot(curves, plot)


def _plot(curves, path) -> None:
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot
    figure, axes = pyplot.subplots(figsize=(6.4, 4.0))
    for name, points in curves.items():
        margins = [min(m, 1e-3) * 1e6 for _, m, _ in points]
        errors = [e for _, _, e in points]
        axes.loglog(errors, margins, 'o-', label=name)
        for (rho, _, _), x, y in zip(points, errors, margins, strict=True):
            axes.annotate(f'ρ={rho:g}', (x, y), textcoords='offset points', xytext=(4, 2),
                          fontsize=7)
    axes.axhline(100.0, color='grey', lw=0.8, ls='--')
    axes.set_xlabel('largest circle error over the window [µrad]')
    axes.set_ylabel('delay margin [µs] (1 ms: beyond)')
    axes.set_title("MVSTC's ρ: delay margin against circle error")
    axes.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=100)


def _plant_values(config):
    """The plant's parameter values as its node would load them."""
    node = config.nodes['plant']
    return params_file_values(list(node.params_files), node.fully_qualified_name, PARAMETERS,
                              dict(node.parameters))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rho', type=float, nargs='+', help="MVSTC's ρ values to compare")
    parser.add_argument('--plot', help='with --rho: write the trade-off figure here (PNG)')
    args = parser.parse_args(argv)
    if args.rho:
        rho_rows(args.rho, args.plot)
        return 0
    print('| experiment | law analysed | stage | delay margin |')
    print('| --- | --- | --- | --- |')
    for name in EXPERIMENTS:
        print(margin_row(name), flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
