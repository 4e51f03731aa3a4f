"""The loop closed from a recording, ROS-free (issue 29): the shipped chirp on a stage,
``identify``'s fit of it (:func:`pos_analysis.identification.identify_paths`) as a model file,
and the controllers started from that file — MVSTC's initial model
(``mvstc.model_file`` / ``mvstc.loaded_model_file``) and a PID tuned on it
(:func:`pos_simulation.pid_design.tune_axis`, as ``make tune-pid MODEL=`` does).

The loaded stage (the antenna mounted from the start): a chirp identifies the 87 Hz stage,
and :func:`loaded_stage_section` compares, over seeds 1–10 and both hysteresis models, MVSTC
started from that model and the PID tuned on it with MVSTC adapting from the unloaded model
(the shipped circle_mvstc_loaded, which switches to its loaded candidate within
milliseconds): the report's section "The loaded stage from its identified model".
"""

from dataclasses import replace
from pathlib import Path
from typing import Dict, Iterable, Tuple

from pos_analysis.identification import identify_paths
from pos_analysis.metrics import tracking_error_stats
from pos_simulation.experiment import ExperimentConfig, load_experiment
from pos_simulation.pid_design import tune_axis
from pos_simulation.simulation import run_experiment
from pos_stage_model.model import LOADED_FREQUENCY_HZ, PATHS, eq27_model, loaded_model
from pos_stage_model.model_file import ModelPath, StageModelFile, write_model_file

__all__ = ['with_parameters', 'identify_stage', 'worst_circle_urad', 'tuned_pid_parameters',
           'LOADED_START', 'LOADED_ACHIEVED_URAD', 'LOADED_MARGIN', 'loaded_stage_section']

LOADED_START = {'mvstc.initial_model': 'zoh_fit_loaded', 'mvstc.observer_pole': 0.8,
                'mvstc.alternate_observer_pole': 0.0, 'mvstc.initial_covariance_y': 1e-30,
                'mvstc.initial_covariance_u': 1e-30}
"""MVSTC started from a loaded stage's model runs it as a switched-to candidate runs
(:mod:`pos_controller.switching`): its dynamics used as they stand (their covariance at the
smallest the parameters allow, 1e-30: no updates), the constant adapting, the observer pole
0.8 the loaded stage's 65-fold noise gain needs (the unloaded standby then takes T = 1).
Adapting the loaded dynamics from the start with the shipped covariances diverges: 350–1,100
µrad on seeds 1–10, measured."""
LOADED_ACHIEVED_URAD = {'bouc_wen': 2.56, 'prandtl_ishlinskii': 3.09}
"""Worst max |e| of MVSTC adapting from the unloaded model, antenna mounted from the start,
t in [2, 4] s, seeds 1–10 (test_mvstc's LOADED_ACHIEVED) [µrad]."""
LOADED_MARGIN = 1.15
"""The acceptance: started from the identified loaded model, within this factor of it."""
EXPERIMENTS = Path('config') / 'experiments'


def with_parameters(config: ExperimentConfig, role: str, parameters: Dict) -> ExperimentConfig:
    """``config`` with ``parameters`` over node ``role``'s own."""
    spec = config.nodes[role]
    return replace(config, nodes={**config.nodes, role: replace(
        spec, parameters={**spec.parameters, **parameters})})


def identify_stage(root: Path, plant: Dict, seed: int, path: Path) -> StageModelFile:
    """The shipped chirp (config/experiments/chirp_open_loop.yaml) on the stage of the plant
    overrides ``plant``, identified and written to ``path`` (the antenna mounted if the
    plant says so from the start)."""
    config = with_parameters(load_experiment(Path(root) / EXPERIMENTS / 'chirp_open_loop.yaml',
                                             {'seed': seed}), 'plant', plant)
    data = run_experiment(config).data
    mounted = plant.get('antenna_load_at_s', -1.0) == 0.0
    model = StageModelFile(identify_paths(data.u_v, data.measured_rad,
                                          config.sample_period_s), mounted,
                           {'experiment': 'chirp_open_loop (ROS-free)', 'seed': str(seed)})
    write_model_file(path, model)
    return model


def worst_circle_urad(root: Path, experiment: str, plant: Dict, controller: Dict,
                      seeds: Iterable[int], window_s: Tuple[float, float]) -> Tuple[float, list]:
    """(worst max |e| over both axes and ``seeds`` in ``window_s`` [µrad], each run's
    (seed, the law's events, what tripped the safety step or None)) of the shipped
    ``experiment`` with the overrides."""
    worst, runs = 0.0, []
    for seed in seeds:
        config = load_experiment(Path(root) / EXPERIMENTS / f'{experiment}.yaml',
                                 {'seed': seed})
        run = run_experiment(with_parameters(with_parameters(config, 'plant', plant),
                                             'controller', controller))
        stats = tracking_error_stats(run.data.steps, run.data.truth_rad,
                                     run.data.reference_rad, config.sample_period_s, window_s)
        worst = max(worst, stats['x'].max_abs_urad, stats['y'].max_abs_urad)
        runs.append((seed, [code for code, _ in getattr(run.law, 'events', [])], run.trip))
    return worst, runs


def tuned_pid_parameters(model: StageModelFile, sample_period_s: float, **search) -> Dict:
    """The controller parameters ``pid_x.*``, ``pid_y.*`` of the PID tuned on ``model``'s
    diagonal paths (:func:`~pos_simulation.pid_design.tune_axis`; ``search``: its maxiter,
    popsize)."""
    micro = model.continuous_model(1.0)           # µrad/V, as the tuning takes Eq. 27
    values = {}
    for axis in 'xy':
        gains, _ = tune_axis(micro.paths[axis * 2], sample_period_s, **search)
        values.update(gains.parameter_values(axis))
    return values


def loaded_stage_section(root: Path, directory: Path, seeds: Iterable[int] = range(1, 11),
                         search=None) -> str:
    """The report's section "The loaded stage from its identified model" (markdown): the
    loaded chirp's fit against the loaded Eq. 27, and per hysteresis model the worst circle
    error over ``seeds`` of MVSTC adapting from the unloaded model, of MVSTC started from the
    identified model (:data:`LOADED_START`) and of the PID tuned on it."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / 'loaded_stage.yaml'
    model = identify_stage(root, {'antenna_load_at_s': 0.0, 'hysteresis_model': 'none'}, 1,
                           path)
    true = loaded_model(eq27_model(1.0), LOADED_FREQUENCY_HZ)
    lines = ['## The loaded stage from its identified model', '',
             'The shipped chirp with the antenna mounted from the start (hysteresis off, '
             'seed 1), identified (`identify`), against the loaded Eq. 27 (every mode scaled '
             f'to {LOADED_FREQUENCY_HZ:g} Hz):', '',
             '| path | DC gain [urad/V] | error | fn [Hz] | error | damping | error |',
             '|---|---|---|---|---|---|---|']
    for name in PATHS:
        got, want = model.paths[name], ModelPath.from_path(true.paths[name])
        cells = []
        for key in ('dc_gain_urad_per_v', 'natural_frequency_hz', 'damping_ratio'):
            value, reference = getattr(got, key), getattr(want, key)
            cells += [f'{value:.5g}', f'{100 * (value / reference - 1):+.2f} %']
        lines.append(f'| G{name} | ' + ' | '.join(cells) + ' |')
    search = search or {'maxiter': 60, 'popsize': 15}
    pid = tuned_pid_parameters(model, 1e-4, **search)
    seeds = list(seeds)
    lines += ['', f'The circle (Eq. 38) on the loaded stage, worst max |e| over seeds '
              f'{seeds[0]}–{seeds[-1]}, t in [2, 4] s [urad]; the acceptance is '
              f'{LOADED_MARGIN:g} x MVSTC adapting from the unloaded model as measured when '
              'the loaded start was added:', '',
              '| hysteresis | MVSTC adapting from the unloaded model | MVSTC from the '
              'identified model | PID tuned on the identified model | acceptance |',
              '|---|---|---|---|---|']
    for hysteresis in ('bouc_wen', 'prandtl_ishlinskii'):
        plant = {'hysteresis_model': hysteresis}
        adapting, _ = worst_circle_urad(root, 'circle_mvstc_loaded', plant, {}, seeds,
                                        (2.0, 4.0))
        started, _ = worst_circle_urad(root, 'circle_mvstc_loaded', plant, {
            **LOADED_START, 'mvstc.loaded_model_file': str(path)}, seeds, (2.0, 4.0))
        tuned, runs = worst_circle_urad(root, 'circle_pid_loaded', plant, pid, seeds,
                                        (2.0, 4.0))
        tripped = sum(1 for _, _, trip in runs if trip is not None)
        limit = LOADED_MARGIN * LOADED_ACHIEVED_URAD[hysteresis]
        lines.append(f'| {hysteresis} | {adapting:.2f} | {started:.2f} | {tuned:.2f}'
                     + (f' ({tripped} runs stopped safely)' if tripped else '')
                     + f' | <= {limit:.2f} |')
    gains = ', '.join(f'{axis}: Ki {pid[f"pid_{axis}.ki_v_per_rad_s"]:.3g}, Kd '
                      f'{pid[f"pid_{axis}.kd_v_s_per_rad"]:.3g}' for axis in 'xy')
    lines += ['', f'The PID tuned on the identified loaded model ({gains}; Ms <= 2 on the '
              'model, as `make tune-pid MODEL=` tunes it, with a shorter search). MVSTC from '
              'the identified model runs it as a switched-to candidate does (its dynamics as '
              'identified, the constant adapting, observer pole 0.8).', '']
    return '\n'.join(lines)
