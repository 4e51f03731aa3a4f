"""Delay margins of the shipped closed-loop experiments: ``make delay-margins``.

    python tools/delay_margins.py                      # the shipped experiments' margins
    python tools/delay_margins.py --controller-file config/controller_mvstc_delay_tolerant.yaml
                                                       # … with that file read after the
                                                       # controller's own, and the circle
                                                       # errors
    python tools/delay_margins.py --adapting 0 20 40 60 80 100 120 140 [--seeds 1 2 3]
                                                       # MVSTC adapting with a drive delay
    python tools/delay_margins.py --measured [--seconds 2]
                                                       # the I/O latency measured here, and
                                                       # the circle with it modelled
    python tools/delay_margins.py --rho 1 3 10 30 100 300 1000 [--gamma 0.4 1.2]
                                  [--plot FILE.png]    # MVSTC's ρ (and γ) against margin
                                                       # and error, and the knee

Each experiment runs without ROS (``pos_simulation.simulation.run_experiment``); the law as
it stands at the end — the PID's gains, or MVSTC frozen at its converged model
(``pos_simulation.delay_margin.frozen_mvstc_controller``) — is closed around the stage model
of that moment (Eq. 27, or the loaded stage once the antenna is mounted) and its delay margin
computed (``delay_margin_s``: the smallest extra drive delay at which the discrete loop is not
stable). Prints one markdown row per experiment. About ten seconds.

``--measured``: the loop's own I/O latency (sensors read to drive written) measured on this
machine, ROS-free, for the PID and MVSTC of circle_pid and circle_mvstc, in-process
(``pos_realtime.loop.run_paced``) and over a remote_stage process on the loopback
(``pos_realtime.remote_link.run_linked``), ``--seconds`` of the circle at real time each; then
each experiment, and each with its law's delay-tolerant params file, simulated with that
latency modelled as the stage's drive delay held constant (``drive_delay_s``, rounded up to
1 µs: in-process its p50 and p99.9, remote its p50, p99 and p99.9), its largest circle error
against the 5 µrad goal and the margin left.

``--rho``: MVSTC's trade-off, for circle_mvstc (unloaded) and circle_mvstc_loaded (the
antenna from the start; MVSTC switches to its loaded model), each ρ (``mvstc.rho``; the
loaded stage's effective ρ is ρ (‖B0‖ / ‖B0 initial‖)^γ) against the delay margin and the
largest circle error over the experiment's window; with ``--gamma`` each of those
``rho_gain_exponent`` values γ too (the unloaded stage's B0 stays near its initial one, so γ
moves the loaded rows); with ``--plot`` a figure of both. Last, per experiment, the knee: the
largest margin whose circle error is within 10 % of the best of the rows.
"""

import argparse
import dataclasses
import math
import sys
from pathlib import Path

import numpy as np

from pos_common.param_spec import params_file_values
from pos_controller.parameters import PARAMETERS as LAW_PARAMETERS
from pos_controller.pid import IndependentPid, PidGains
from pos_plant_sim.parameters import PARAMETERS
from pos_plant_sim.plant import plant_config
from pos_simulation.delay_margin import delay_margin_s, frozen_mvstc_controller
from pos_simulation.experiment import load_experiment
from pos_simulation.pid_design import NOTCHED_DESIGN, pid_controller, scaled_gains
from pos_simulation.simulation import run_experiment, simulate
from pos_stage_model.model import eq27_model, loaded_model

ROOT = Path(__file__).resolve().parents[1]
EXPERIMENTS = ('circle_pid', 'circle_mvstc', 'circle_mvstc_loaded', 'circle_mvstc_load_switch',
               'ellipse_pid', 'ellipse_mvstc')


def _with_node(config, role, parameters=None, params_file=None):
    """``config`` with node ``role``'s parameters overridden by ``parameters`` and the params
    file ``params_file`` read after its own."""
    node = config.nodes[role]
    files = node.params_files + ((Path(params_file).resolve(),) if params_file else ())
    nodes = dict(config.nodes)
    nodes[role] = dataclasses.replace(node, params_files=files,
                                      parameters={**node.parameters, **(parameters or {})})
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


def margin_row(name: str, controller_file=None) -> str:
    """The markdown row of experiment ``name``'s delay margin; with ``controller_file`` (a
    params file read after the controller's own) that law's, and its largest circle error
    over the window."""
    config = load_experiment(ROOT / 'config/experiments' / f'{name}.yaml')
    if controller_file is not None:
        config = _with_node(config, 'controller', params_file=controller_file)
    run, controller, which, model, loaded = _analysed(config)
    margin = _text(_margin_s(controller, config, model), config.sample_period_s)
    row = f"| {name} | {which} | {'loaded' if loaded else 'unloaded'} | {margin} |"
    if controller_file is None:
        return row
    error = _window_error_urad(run, config)
    return row + (' stopped safely |' if error is None
                  else f' {error[0]:.2f}, {error[1]:.2f} µrad |')


def _effective_rho(law) -> float:
    """ρ (‖B0‖ / ‖B0 initial‖)^γ of MVSTC as it stands (its weighting's ρ)."""
    b0 = law.state.theta[4:6].T
    ratio = np.linalg.norm(b0) / np.linalg.norm(law.state.b0_initial)
    config = law.config
    alternate = law.state.counts[0]['candidate'] != 0 and config.alternate_rho >= 0
    rho = config.alternate_rho if alternate else config.rho
    return float(rho * ratio ** config.rho_gain_exponent)


def knee(points):
    """The knee of (label, margin [s], circle error [µrad]) points: the largest margin whose
    error is within 10 % of the best error (the issue's rule); None if no points."""
    if not points:
        return None
    best = min(error for _, _, error in points)
    return max((p for p in points if p[2] <= 1.1 * best), key=lambda p: p[1])


def rho_rows(rhos, gammas=None, plot=None) -> None:
    """MVSTC's ρ (and γ) against its delay margin and the circle's largest error (module
    docstring), then the knee per experiment."""
    print('| experiment | ρ | γ | effective ρ at the end | delay margin | largest circle error '
          'over the window (x, y) µrad |')
    print('| --- | --- | --- | --- | --- | --- |')
    curves = {}
    for name in ('circle_mvstc', 'circle_mvstc_loaded'):
        base = load_experiment(ROOT / 'config/experiments' / f'{name}.yaml')
        for gamma in gammas or [None]:
            for rho in rhos:
                overrides = {'mvstc.rho': rho}
                if gamma is not None:
                    overrides['mvstc.rho_gain_exponent'] = gamma
                config = _with_node(base, 'controller', overrides)
                run, controller, _, model, _ = _analysed(config)
                law_gamma = run.law.config.rho_gain_exponent
                margin = _margin_s(controller, config, model)
                head = (f'| {name} | {rho:g} | {law_gamma:g} | '
                        f'{_effective_rho(run.law):.3g} | {_text(margin, config.sample_period_s)}')
                error = _window_error_urad(run, config)
                if error is None:
                    print(f'{head} | stopped safely at t = {_last_time_s(run, config):.4f} s |',
                          flush=True)
                    continue
                curves.setdefault((name, law_gamma), []).append(
                    (rho, margin, float(np.max(error))))
                print(f'{head} | {error[0]:.2f}, {error[1]:.2f} |', flush=True)
    for name in ('circle_mvstc', 'circle_mvstc_loaded'):
        points = [(f'ρ={rho:g} γ={gamma:g}', margin, error)
                  for (curve, gamma), rows in curves.items() if curve == name
                  for rho, margin, error in rows if not math.isnan(margin)]
        chosen = knee(points)
        if chosen is not None:
            print(f'knee of {name}: {chosen[0]}, margin {_text(chosen[1], 1e-4)}, circle error '
                  f'{chosen[2]:.2f} µrad (best {min(p[2] for p in points):.2f})')
    # One setting serves both stages: per (ρ, γ), the smaller margin and the larger error.
    both = {}
    for (_, gamma), rows in curves.items():
        for rho, margin, error in rows:
            both.setdefault((rho, gamma), []).append((margin, error))
    points = [(f'ρ={rho:g} γ={gamma:g}', min(m for m, _ in pairs), max(e for _, e in pairs))
              for (rho, gamma), pairs in both.items() if len(pairs) == 2]
    chosen = knee(points)
    if chosen is not None:
        print(f'knee of both (the worse of the two per setting): {chosen[0]}, margin '
              f'{_text(chosen[1], 1e-4)}, circle error {chosen[2]:.2f} µrad '
              f'(best {min(p[2] for p in points):.2f})')
    if plot:
        _plot(curves, plot)


def _plot(curves, path) -> None:
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot
    figure, axes = pyplot.subplots(figsize=(6.4, 4.4))
    for (name, gamma), points in curves.items():
        margins = [min(m, 1e-3) * 1e6 for _, m, _ in points]
        errors = [e for _, _, e in points]
        axes.loglog(errors, margins, 'o-', label=f'{name}, γ={gamma:g}')
        for (rho, _, _), x, y in zip(points, errors, margins, strict=True):
            axes.annotate(f'ρ={rho:g}', (x, y), textcoords='offset points', xytext=(4, 2),
                          fontsize=7)
    axes.axhline(100.0, color='grey', lw=0.8, ls='--')
    axes.set_xlabel('largest circle error over the window [µrad]')
    axes.set_ylabel('delay margin [µs] (1 ms: beyond)')
    axes.set_title("MVSTC's ρ and γ: delay margin against circle error")
    axes.legend(fontsize=7)
    figure.tight_layout()
    figure.savefig(path, dpi=100)


PID_SCALES = (0.05, 0.07, 0.1, 0.15, 0.2, 0.25, 0.35, 0.5, 0.75, 1.0)
"""The PID candidates' gains (Ki, Kd, Kp) as fractions of a design's: less gain, more margin."""
DELAY_TUNED_PID = (PidGains(0.0255, 1.10e6, 0.177, 0.0), PidGains(0.0466, 1.19e6, 0.196, 0.0))
"""``pid_design.tune_axis(delay_s=1e-4)`` without a notch (maxiter 100, popsize 15): Ms ≤ 2
over 0 … 100 µs leaves |L(1 Hz)| 42 (x) and 45 (y)."""


def pid_candidates():
    """(label, (gains x, gains y)) of the PID trade-off: the shipped gains and the notched
    design, each scaled by PID_SCALES, and the delay-tuned PID without a notch."""
    values = params_file_values(ROOT / 'config' / 'controller_pid.yaml', 'controller',
                                LAW_PARAMETERS)
    shipped = tuple(PidGains.from_values(values, axis) for axis in 'xy')
    out = [(f'shipped x {scale:g}', tuple(scaled_gains(g, scale) for g in shipped))
           for scale in PID_SCALES]
    out += [(f'notched x {scale:g}', (scaled_gains(NOTCHED_DESIGN, scale),) * 2)
            for scale in PID_SCALES]
    out.append(('delay-tuned, no notch', DELAY_TUNED_PID))
    return out


def _step_text(gains, seeds) -> str:
    """The 200 µrad shaped x step (2 ms rise, as the step experiments) on the default
    stage: settling time and overshoot per seed."""
    from pos_analysis.metrics import step_responses
    from pos_plant_sim.plant import plant_config_from_file
    from pos_simulation.simulation import simulate
    from pos_trajectory.shapes import Step
    parts = []
    for seed in seeds:
        stage = plant_config_from_file(ROOT / 'config' / 'plant.yaml', 1e-4, seed=seed)
        data = simulate(stage, IndependentPid(*gains, 1e-4), Step('x', 200e-6, 0.01,
                                                                  rise_s=0.002), 0.08)
        (step,) = step_responses(data.reference_rad, data.truth_rad, 1e-4)
        parts.append(f'seed {seed} settles in {step.settling_time_s * 1e3:.1f} ms, '
                     f'overshoot {step.overshoot_percent:.1f} %')
    return '200 urad x step: ' + '; '.join(parts)


def pid_rows(plot=None, seeds=None) -> None:
    """The PID's trade-off on circle_pid (the default stage: hysteresis, sensor noise):
    each candidate's delay margin (2 × 2 loop) and largest circle error (the largest over
    ``seeds`` if given, else the experiment's seed), then the knee."""
    print('| PID | delay margin | largest circle error over the window (x, y) µrad |')
    print('| --- | --- | --- |')
    base = load_experiment(ROOT / 'config/experiments/circle_pid.yaml')
    points = []
    for label, gains in pid_candidates():
        config = _with_node(base, 'controller', {**gains[0].parameter_values('x'),
                                                 **gains[1].parameter_values('y')})
        errors, margin, stopped = [], float('nan'), None
        for seed in seeds or [config.seed]:
            run, controller, _, model, _ = _analysed(dataclasses.replace(config, seed=seed))
            margin = _margin_s(controller, config, model)
            error = _window_error_urad(run, config)
            if error is None:
                stopped = (f'stopped safely at t = {_last_time_s(run, config):.4f} s '
                           f'(seed {seed})')
                break
            errors.append(error)
        if stopped:
            print(f'| {label} | {_text(margin, config.sample_period_s)} | {stopped} |',
                  flush=True)
            continue
        error = np.max(errors, axis=0)
        points.append((label, margin, float(np.max(error))))
        print(f'| {label} | {_text(margin, config.sample_period_s)} | {error[0]:.2f}, '
              f'{error[1]:.2f} |', flush=True)
    chosen = knee(points)
    print(f'knee: {chosen[0]}, margin {_text(chosen[1], 1e-4)}, circle error {chosen[2]:.2f} '
          f'µrad (best {min(p[2] for p in points):.2f})')
    candidates = dict(pid_candidates())
    for label in ('shipped x 1', chosen[0]):
        print(f'{label}: {_step_text(candidates[label], seeds or [1])}')
    if plot:
        import matplotlib
        matplotlib.use('Agg')
        from matplotlib import pyplot
        figure, axes = pyplot.subplots(figsize=(6.4, 4.4))
        for family in ('shipped', 'notched', 'delay-tuned'):
            rows = [p for p in points if p[0].startswith(family)]
            axes.loglog([e for _, _, e in rows], [min(m, 1e-3) * 1e6 for _, m, _ in rows],
                        'o-', label=family)
            for label, m, e in rows:
                axes.annotate(label.split(' x ')[-1] if ' x ' in label else '',
                              (e, min(m, 1e-3) * 1e6), textcoords='offset points',
                              xytext=(4, 2), fontsize=7)
        axes.axhline(100.0, color='grey', lw=0.8, ls='--')
        axes.axvline(5.0, color='grey', lw=0.8, ls=':')
        axes.set_xlabel('largest circle error over the window [µrad] (circle_pid)')
        axes.set_ylabel('delay margin [µs] (1 ms: beyond)')
        axes.set_title("The PID's gains: delay margin against circle error")
        axes.legend(fontsize=8)
        figure.tight_layout()
        figure.savefig(plot, dpi=100)


def _circle_error_urad(config):
    """The largest |truth − reference| over the experiment's window [µrad] (x, y), or None
    if it stopped safely before the window's end."""
    return _window_error_urad(run_experiment(config), config)


def _last_time_s(run, config) -> float:
    """The time of a run's last recorded step [s]."""
    return float(run.data.steps[-1] * config.sample_period_s)


def _window_error_urad(run, config):
    """:func:`_circle_error_urad` of a run of ``config``."""
    time_s = run.data.steps * config.sample_period_s
    window = (time_s >= config.report_window_s[0]) & (time_s <= config.report_window_s[1])
    if run.trip is not None or not window.any():
        return None
    return np.max(np.abs(run.data.truth_rad - run.data.reference_rad)[window], axis=0) * 1e6


def _law_and_circle(config, seconds):
    """(law, reference (steps + 1, 2) [rad], steps) of ``seconds`` of ``config``'s run, its
    law fresh from its controller's parameters."""
    from pos_controller.laws import make_control_law
    from pos_trajectory.parameters import PARAMETERS as SHAPE_PARAMETERS, shape_from_parameters
    ts, steps = config.sample_period_s, int(round(seconds / config.sample_period_s))
    law = make_control_law(config.nodes['controller'].values(LAW_PARAMETERS), ts)
    shape = shape_from_parameters(config.nodes['trajectory'].values(SHAPE_PARAMETERS))
    return law, np.column_stack(shape.sample(np.arange(steps + 1) * ts)), steps


def _io_latency_in_process(config, seconds):
    """The I/O latency [ns] of every step of ``seconds`` of ``config``'s circle run paced at
    real time on the simulated stage in this process."""
    from pos_realtime.loop import run_paced
    from pos_realtime.seam import SimulatedStage
    ts = config.sample_period_s
    law, reference, steps = _law_and_circle(config, seconds)
    stage = SimulatedStage(plant_config(_plant_values(config), ts, config.seed))
    run_paced(stage, law, reference, 1000, pace='max')          # compiled before timing
    law, _, _ = _law_and_circle(config, seconds)
    stage = SimulatedStage(plant_config(_plant_values(config), ts, config.seed))
    return run_paced(stage, law, reference, steps, pace=1.0).io_latency_ns


def _io_latency_remote(config, seconds):
    """The I/O latency [ns] of the steps whose sample came, of ``seconds`` of ``config``'s
    circle over a remote_stage process (its default plant) on the loopback."""
    import subprocess
    from pos_plant_sim.plant import StagePlant
    from pos_realtime.loop import PLANT_COLUMNS
    from pos_realtime.remote_link import RemoteLink, load_kernel, run_linked
    ts = config.sample_period_s
    law, reference, steps = _law_and_circle(config, seconds)
    plant = StagePlant(plant_config(PARAMETERS.defaults(), ts, config.seed))
    load_kernel(law, plant.state)
    stage = subprocess.Popen([sys.executable, '-m', 'pos_realtime.remote_stage', '--port', '0',
                              '--seed', str(config.seed), '--link-timeout-s', '1'],
                             stdout=subprocess.PIPE, text=True)
    try:
        port = int(stage.stdout.readline().rsplit(':', 1)[1])
        row = sum(width for _, width in PLANT_COLUMNS) + len(plant.state.hysteresis)
        link = RemoteLink(('127.0.0.1', port), ts, row, timeout_s=2.0)
        try:
            run = run_linked(link, law, reference, steps, row_width_plant=plant.state)
        finally:
            link.close()
        stage.terminate()                   # SIGTERM: it ramps, reports, ends
        stage.wait(timeout=30)
    finally:
        if stage.poll() is None:
            stage.kill()
            stage.wait()
        stage.stdout.close()
    skipped = np.concatenate([[False], np.all(run.truth[1:] == run.truth[:-1], axis=1)])
    return run.io_latency_ns[~skipped]


LATENCY_CASES = (('circle_pid', None),
                 ('circle_pid', 'config/controller_pid_delay_tolerant.yaml'),
                 ('circle_mvstc', None),
                 ('circle_mvstc', 'config/controller_mvstc_delay_tolerant.yaml'))
"""(experiment, controller params file read after its own, or None) of :func:`measured_rows`:
the shipped laws and their delay-tolerant files, each modelled with its experiment's
measured latency (a file changes gains, not the work of a step)."""


def measured_rows(seconds: float) -> None:
    """The I/O latency measured and the circle with it modelled (module docstring)."""
    print('| experiment | stage | I/O latency p50 | p99 | p99.9 | max |')
    print('| --- | --- | --- | --- | --- | --- |')
    latencies = {}
    for name in dict.fromkeys(name for name, _ in LATENCY_CASES):
        config = load_experiment(ROOT / 'config/experiments' / f'{name}.yaml')
        for where, measure in (('in-process', _io_latency_in_process),
                               ('remote', _io_latency_remote)):
            io_us = measure(config, seconds) / 1e3
            p50, p99, p999 = np.percentile(io_us, [50.0, 99.0, 99.9])
            latencies.setdefault(name, {})[where] = {'p50': p50, 'p99': p99, 'p99.9': p999}
            print(f'| {name} | {where} | {p50:.1f} µs | {p99:.1f} µs | {p999:.1f} µs | '
                  f'{io_us.max():.1f} µs |', flush=True)
    print()
    print('| experiment | drive delay modelled | largest circle error (x, y) | goal ≤ 5 µrad | '
          'delay margin | left beyond it |')
    print('| --- | --- | --- | --- | --- | --- |')
    for name, controller_file in LATENCY_CASES:
        stages = latencies[name]
        base = load_experiment(ROOT / 'config/experiments' / f'{name}.yaml')
        if controller_file is not None:
            base = _with_node(base, 'controller', params_file=ROOT / controller_file)
            name = f'{name} + {Path(controller_file).stem}'
        _, controller, _, model, _ = _analysed(base)
        margin = _margin_s(controller, base, model)
        for where, label in (('in-process', 'p50'), ('in-process', 'p99.9'),
                             ('remote', 'p50'), ('remote', 'p99'), ('remote', 'p99.9')):
            delay_us = math.ceil(stages[where][label])
            label = f'{where} {label}'
            config = _with_node(base, 'plant', {'drive_delay_s': delay_us * 1e-6})
            error = _circle_error_urad(config)
            error_text = ('stopped safely' if error is None
                          else f'{error[0]:.2f}, {error[1]:.2f} µrad')
            met = error is not None and max(error) <= 5.0
            print(f'| {name} | {delay_us} µs ({label}) | {error_text} | '
                  f'{"met" if met else "NOT met"} | {_text(margin, base.sample_period_s)} | '
                  f'{margin * 1e6 - delay_us:.1f} µs |', flush=True)


ADAPTING_CASES = (
    ('unloaded', 'shipped (ρ 10)', {}, {}),
    ('unloaded', 'ρ 300', {'mvstc.rho': 300.0}, {}),
    ('loaded from the start', 'shipped (ρ 10)', {}, {'antenna_load_at_s': 0.0}),
    ('loaded from the start', 'alternate ρ 3', {'mvstc.alternate_rho': 3.0},
     {'antenna_load_at_s': 0.0}),
    ('mounted at 0.5 s', 'shipped (ρ 10)', {}, {'antenna_load_at_s': 0.5}),
    ('mounted at 0.5 s', 'alternate ρ 3', {'mvstc.alternate_rho': 3.0},
     {'antenna_load_at_s': 0.5}),
    ('mounted at 0.5 s', 'ρ 300, alternate ρ 3', {'mvstc.rho': 300.0,
                                                  'mvstc.alternate_rho': 3.0},
     {'antenna_load_at_s': 0.5}),
)
"""(stage, law, controller overrides, plant overrides) of :func:`adapting_rows`."""


def adapting_rows(delays_us, seeds) -> None:
    """MVSTC adapting (not frozen) with a drive delay: the circle on the linear stage
    (hysteresis off, sensor noise on) for 2 s, per case of :data:`ADAPTING_CASES` and delay,
    the largest error over the last second, the worst of ``seeds``, or 'lost' (over 20
    µrad) / 'fell back' (the guard handed over)."""
    from pos_controller.laws import make_control_law
    from pos_trajectory.shapes import Ellipse
    circle = Ellipse(600e-6, 600e-6, 1.0, 0.0)
    base = load_experiment(ROOT / 'config/experiments/circle_mvstc.yaml')
    ts = base.sample_period_s
    print('| stage | MVSTC | ' + ' | '.join(f'{d:g} µs' for d in delays_us) + ' |')
    print('| --- | --- |' + ' --- |' * len(delays_us))
    for stage, label, controller, plant in ADAPTING_CASES:
        cells = []
        for delay_us in delays_us:
            worst, verdict = 0.0, ''
            for seed in seeds:
                law = make_control_law(base.nodes['controller'].values(
                    LAW_PARAMETERS, controller), ts)
                values = dict(_plant_values(base), hysteresis_model='none',
                              drive_delay_s=delay_us * 1e-6, **plant)
                data = simulate(plant_config(values, ts, seed), law, circle, 2.0)
                error = float(np.max(np.abs(data.truth_rad - data.reference_rad)
                                     [len(data.u_v) // 2:]) * 1e6)
                worst = max(worst, error)
                if law.state.counts[0]['fallen_back']:
                    verdict = 'fell back'
            cells.append(verdict or ('lost' if worst > 20.0 else f'{worst:.2f}'))
        print(f'| {stage} | {label} | ' + ' | '.join(cells) + ' |', flush=True)


def _plant_values(config):
    """The plant's parameter values as its node would load them."""
    node = config.nodes['plant']
    return params_file_values(list(node.params_files), node.fully_qualified_name, PARAMETERS,
                              dict(node.parameters))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rho', type=float, nargs='+', help="MVSTC's ρ values to compare")
    parser.add_argument('--gamma', type=float, nargs='+',
                        help="with --rho: MVSTC's rho_gain_exponent values to compare")
    parser.add_argument('--pid', action='store_true',
                        help="the PID's trade-off (gains and notch) on circle_pid, and the knee")
    parser.add_argument('--seeds', type=int, nargs='+',
                        help='with --pid: the circle error is the largest over these seeds')
    parser.add_argument('--plot', help='with --rho or --pid: write the trade-off figure here '
                        '(PNG)')
    parser.add_argument('--measured', action='store_true',
                        help="the loop's I/O latency measured here, and the circle with it "
                             'modelled')
    parser.add_argument('--seconds', type=float, default=2.0,
                        help='with --measured: seconds of the circle at real time per run')
    parser.add_argument('--adapting', type=float, nargs='+', metavar='DELAY_US',
                        help='MVSTC adapting with these drive delays [µs]: the circle error '
                             'per case, the worst of --seeds (default 1 2 3)')
    parser.add_argument('--controller-file',
                        help="the margins (and circle errors) with this params file read "
                             "after each experiment's controller files, e.g. "
                             'config/controller_mvstc_delay_tolerant.yaml')
    args = parser.parse_args(argv)
    if args.controller_file is not None and not Path(args.controller_file).is_file():
        parser.error(f'--controller-file = {args.controller_file!r}: no such file')
    modes = [name for name in ('pid', 'rho', 'adapting', 'measured') if getattr(args, name)]
    if len(modes) > 1 or (modes and args.controller_file is not None):
        parser.error(f"--{' and --'.join(modes + ['controller-file'] * bool(args.controller_file))}"
                     ': one of --pid, --rho, --adapting, --measured, --controller-file at a '
                     'time')
    if args.adapting:
        adapting_rows(args.adapting, args.seeds or [1, 2, 3])
        return 0
    if args.measured:
        if not 0 < args.seconds <= 600:
            parser.error(f'--seconds = {args.seconds}: must be in (0, 600]')
        measured_rows(args.seconds)
        return 0
    if args.pid:
        pid_rows(args.plot, args.seeds)
        return 0
    if args.rho:
        rho_rows(args.rho, args.gamma, args.plot)
        return 0
    if args.controller_file is not None:
        print('| experiment | law analysed | stage | delay margin | largest circle error '
              '(x, y) |')
        print('| --- | --- | --- | --- | --- |')
        for name in EXPERIMENTS:
            print(margin_row(name, args.controller_file), flush=True)
        return 0
    print('| experiment | law analysed | stage | delay margin |')
    print('| --- | --- | --- | --- |')
    for name in EXPERIMENTS:
        print(margin_row(name), flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
