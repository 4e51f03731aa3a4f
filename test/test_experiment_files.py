"""Every shipped experiment file runs and prints its metrics: through the separate nodes, or,
where another test already takes its code path through the nodes (``MIRRORED``), on the
ROS-free loop, which gives the nodes' numbers bit for bit (checked on every node run here).

Long experiments are shortened (duration and window overridden); the staircase and the
hysteresis cycle run in full, since their acceptance is a number: 15 urad resolved on both
axes, and the loop ratio the plant was calibrated to.
"""

import contextlib
import io
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from harness import ROOT, decode_with_rosbags
from pos_simulation.experiment import load_experiment
from pos_experiment.orchestrator import Orchestrator
from pos_simulation.simulation import run_experiment, simulate_experiment
from pos_analysis.metrics import last_cycle
from pos_analysis.summarize import main as summarize_main
from pos_stage_model.hysteresis_ratio import loop_ratio
from pos_analysis.signals import read_signals
from pos_analysis.summary import format_summary, summarize
from pos_recording.bag import BagReader

EXPERIMENTS = sorted((ROOT / 'config' / 'experiments').glob('*.yaml'))
SHORTENED = {'duration_s': 0.3, 'report_window_s': [0.1, 0.3]}
FULL = {path.stem for path in EXPERIMENTS
        if path.stem.startswith(('staircase', 'hysteresis', 'step'))}
TS = 1e-4
STEP_LIMITS = {'pid': (0.0026, 5.0), 'mvstc': (0.0050, 1.5)}
"""(3 % settling time [s], overshoot [%]) of the shaped 200 urad steps: achieved PID
2.2-2.3 ms and 3.8-4.2 %, MVSTC 4.7-4.8 ms and 0.8-1.2 % (seeds 1-5), plus a margin."""


def test_if_the_experiments_are_listed_then_every_paper_experiment_has_a_file():
    names = {path.stem for path in EXPERIMENTS}
    assert {'step_x_pid', 'step_y_pid', 'staircase_15urad_pid', 'circle_pid', 'ellipse_pid',
            'hysteresis_open_loop', 'chirp_open_loop'} <= names


MIRRORED = {
    'step_y_pid': 'step_x_pid (the other axis)',
    'step_y_mvstc': 'step_x_pid (the other axis, the other law: staircase_15urad_mvstc)',
    'step_x_mvstc': 'step_x_pid (the same shape; MVSTC: staircase_15urad_mvstc)',
    'staircase_5urad_mvstc': 'staircase_15urad_mvstc (a smaller stair)',
    'staircase_15urad_pid': 'staircase_15urad_mvstc (the same shape; PID: step_x_pid)',
    'circle_mvstc': "test_hostile.py's circle under a flood, test_mvstc_nodes.py's retunes",
    'circle_pid': "test_experiment.py's two namespaced circles",
    'ellipse_mvstc': 'the circle (the same shape with a phase)',
    'ellipse_pid': 'the circle (the same shape with a phase)',
    'circle_mvstc_loaded': 'circle_mvstc_load_switch (the same antenna_load_at_s, there mid-run, '
                           'here 0; two params files a node merges: staircase_15urad_mvstc)',
    'circle_pid_loaded': 'circle_mvstc_load_switch (the loaded stage; PID: step_x_pid)',
    'circle_mvstc_realtime': "test_loop_node.py's circle_mvstc through the loop node (pace max, "
                             'the lockstep numbers bit for bit) and its trajectory killed at '
                             'pace realtime',
}
"""Experiments whose node run would repeat another's code path (the node run named here):
checked on the ROS-free loop below, which gives the nodes' numbers bit for bit
(test_hostile.py). What stays through the nodes covers every law (PID, MVSTC, open loop),
every trajectory the trajectory node samples (step, staircase, circle, hysteresis cycle,
chirp), the stage unloaded and loaded (the antenna mounted mid-run), and every metric read
back from a recording."""
THROUGH_NODES = [path for path in EXPERIMENTS if path.stem not in MIRRORED]
TRACKING_LIMIT_URAD = 4.0
"""Max |e| of the circles and ellipses, seed 1, over their report windows: at most 3.54 urad
achieved (MVSTC ellipse, y, t in [1, 4] s; the loaded MVSTC circle 2.21 in [2, 4] s), plus
13 %."""
MOUNT_AT_S = 0.15
"""When the shortened load-switch run mounts the antenna (it ships at 2 s, after the 0.3 s
the run is shortened to)."""


@pytest.mark.parametrize('name', sorted(MIRRORED))
def test_if_a_mirrored_experiment_runs_without_ros_then_it_meets_the_same_limits(name):
    """The same experiment file on the ROS-free loop (the nodes' numbers bit for bit:
    test_hostile.py, and every node run below): the steps' settling and overshoot limits on
    their axis, the staircases resolved on both axes, the circles' and ellipses' error (the
    loaded MVSTC circle too); the PID on the loaded stage (unstable there: the unloaded
    gains) stops safely, as its file expects."""
    config = load_experiment(ROOT / 'config' / 'experiments' / f'{name}.yaml')
    run = run_experiment(config)
    summary = summarize(run.data, config.report_window_s, config.metrics)
    if config.expect == 'stopped_safely':
        assert run.trip is not None and run.trip.done
        assert summary.steps == run.trip.step + len(run.safety.ramp) - 1 < config.total_steps
        return
    assert run.trip is None and summary.steps == config.total_steps
    if 'step_response' in config.metrics:
        (step,) = summary.step_metrics
        settling, overshoot = STEP_LIMITS[name.rsplit('_', 1)[1]]
        assert step.axis == name.split('_')[1] and step.amplitude_urad == pytest.approx(200.0)
        assert step.settling_time_s < settling and step.overshoot_percent < overshoot
    elif 'staircase' in config.metrics:
        assert [s.axis for s in summary.staircases] == ['x', 'y']
        size = 5.0 if name.startswith('staircase_5urad') else 15.0
        assert all(s.resolved and s.step_urad == pytest.approx(size)
                   for s in summary.staircases)
    else:
        assert summary.window_s == pytest.approx(tuple(config.report_window_s), abs=TS)
        assert all(stats.max_abs_urad < TRACKING_LIMIT_URAD
                   for stats in summary.errors.values()), summary.errors


@pytest.mark.nodes
@pytest.mark.parametrize('path', THROUGH_NODES, ids=[p.stem for p in THROUGH_NODES])
def test_if_an_experiment_file_runs_then_it_completes_and_reports_its_metrics(
        tmp_path, monkeypatch, path: Path):
    # By its installed name, from a directory that is not the repository: the copies
    # colcon installed (test_config_files checks they equal config/) and their params files.
    monkeypatch.chdir(tmp_path)
    overrides = {'stall_timeout_s': 10.0}
    if path.stem not in FULL:
        overrides.update(SHORTENED)
    config = load_experiment(path.stem, overrides)
    assert config.source_path.parts[-5:-1] == ('share', 'pos_experiment', 'config',
                                               'experiments')
    mounting = path.stem == 'circle_mvstc_load_switch'
    if mounting:       # the mount inside the shortened run
        plant = config.nodes['plant']
        config = replace(config, nodes={**config.nodes, 'plant': replace(
            plant, parameters={**plant.parameters, 'antenna_load_at_s': MOUNT_AT_S})})
    assert config.output_dir == tmp_path / 'runs'
    result = Orchestrator(config, progress=None).run()
    assert result.ok, result.failure
    summary = result.summary
    text = format_summary(summary)
    assert summary.steps == config.total_steps
    assert (result.run_dir / 'plots' / 'tracking.png').is_file()
    metrics = config.metrics
    # Every number again, from the recording decoded by rosbags and computed here.
    decoded = decode_with_rosbags(result.bag_dir)
    truth, reference = decoded['truth'], decoded['reference'][:len(decoded['truth'])]
    assert len(truth) == config.total_steps
    # The nodes are the ROS-free loop bit for bit, on this experiment's stage, law and shape
    # (what lets MIRRORED run there).
    data, _ = simulate_experiment(config)
    np.testing.assert_array_equal(truth, data.truth_rad)
    np.testing.assert_array_equal(decoded['measured'], data.measured_rad)
    np.testing.assert_array_equal(decoded['u'], data.u_v)
    steps = np.arange(len(truth))
    start, end = (np.round(np.array(config.report_window_s) / TS)).astype(int)
    error = (truth - reference)[(steps >= start) & (steps <= end)] / 1e-6
    for index, axis in enumerate('xy'):
        stats = summary.errors[axis]
        assert stats.max_abs_urad == pytest.approx(np.max(np.abs(error[:, index])), rel=1e-12)
        assert stats.rms_urad == pytest.approx(np.sqrt(np.mean(error[:, index]**2)), rel=1e-9)
    if 'step_response' in metrics:
        (step,) = summary.step_metrics
        axis = 'xy'.index(step.axis)
        assert step.axis == path.stem.split('_')[1]
        assert step.amplitude_urad == pytest.approx(200.0)
        moving = np.flatnonzero(np.diff(reference[:, axis]) != 0)
        first, final = moving[0] + 1, reference[moving[-1] + 1, axis]
        after = truth[first:, axis] - final
        outside = np.flatnonzero(np.abs(after) > 0.03 * 200e-6)
        assert step.settling_time_s == pytest.approx((outside[-1] + 1) * TS, abs=1e-12)
        assert step.overshoot_percent == pytest.approx(
            max(0.0, after.max() / 200e-6 * 100), abs=1e-9)
        # Achieved over seeds 1-5 (ROS-free, test_pid.py / test_mvstc.py) and here, seed 1.
        limits = STEP_LIMITS[path.stem.rsplit('_', 1)[1]]
        assert step.settling_time_s <= limits[0] and step.overshoot_percent <= limits[1]
        assert f'step {step.axis}' in text and (result.run_dir / 'plots/steps.png').is_file()
    if 'staircase' in metrics:
        assert [s.axis for s in summary.staircases] == ['x', 'y']
        size = 5.0 if '5urad' in path.stem.replace('15urad', '') else 15.0
        assert all(s.resolved and s.step_urad == pytest.approx(size)
                   for s in summary.staircases), text
        assert text.count('RESOLVED') == 2
        for stairs in summary.staircases:
            axis = 'xy'.index(stairs.axis)
            edges = [0, *(np.flatnonzero(np.diff(reference[:, axis]) != 0) + 1), len(truth)]
            means = [np.mean(truth[(a + b) // 2:b, axis]) / 1e-6
                     for a, b in zip(edges[:-1], edges[1:], strict=True)]
            assert [stair.mean_urad for stair in stairs.stairs] == pytest.approx(means,
                                                                                  rel=1e-9)
    if 'hysteresis_loop' in metrics:
        (loop,) = summary.loops
        assert loop.input_amplitude_v == pytest.approx(5.0, rel=1e-3)
        assert loop.ratio == pytest.approx(0.13, abs=0.01)
        u = decoded['u'][:, 0]                # θ(k+1) against u(k), over the last cycle
        cycle = last_cycle(u[:-1])
        assert loop.ratio == pytest.approx(loop_ratio(u[:-1][cycle], truth[1:, 0][cycle])[1],
                                           rel=1e-12)
        assert 'hysteresis x' in text
    if 'frequency_response' in metrics:
        assert 'xx' in summary.responses and 'Gxx' in text
    if mounting:       # the truth flags the mount from its step on, and one event says so
        mount = round(MOUNT_AT_S / TS)
        loaded = read_signals(result.bag_dir).truth
        assert loaded.steps[loaded['antenna_loaded'][:, 0] == 1].tolist() == \
            list(range(mount, config.total_steps))
        switches = [item.message for item in BagReader(result.bag_dir).messages(['/pos/events'])
                    if item.message.code == 'antenna_load_switch']
        assert [(e.step, e.source) for e in switches] == [(mount, '/plant')]
    # The recording alone gives the same summary: the window and the metrics are stored in
    # it (a check of what the bag holds, not of the numbers, which are checked above).
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert summarize_main([str(result.bag_dir)]) == 0
    from_bag = [line for line in printed.getvalue().splitlines()
                if not line.startswith(('recording', 'messages'))]
    from_run = [line for line in text.splitlines()
                if not line.startswith(('recording', 'messages', 'complete'))]
    assert any(line.startswith('wall time') for line in from_bag)   # stored in the bag
    assert from_bag == from_run
