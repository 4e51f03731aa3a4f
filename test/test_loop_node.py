"""The real-time mode end to end: ``pace:`` in the experiment file, the loop node
(pos_realtime.loop_node) in the plant's and the controller's place, through the orchestrator
with the trajectory node and the recorder as real processes; the recording's sample blocks
against the lockstep numbers."""

import os
import threading
import time
import subprocess
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import yaml

from harness import ROOT, child_pids, executable, experiment_copy
from pos_analysis.deadline import deadline_stats, longest_run
from pos_analysis.signals import read_signals
from pos_analysis.summary import load_run, summarize
from pos_controller.safety import SAFETY_CAUSES
from pos_pointing_msgs.msg import ReferenceChunk
from pos_realtime.loop import (TIMING_AVAILABLE, TIMING_MAX_IN_ROW, TIMING_RUN,
                               _missed_too_long, new_timing)
from pos_realtime.loop_node import LoopNode
from pos_realtime.memory import ReleaseBehind
from pos_recording.bag import BagReader
from pos_simulation.errors import ExperimentConfigError
from pos_simulation.experiment import load_experiment
from pos_simulation.simulation import run_experiment

RUN = executable('pos_experiment', 'run_experiment')


def _run(path: Path, timeout: float = 240):
    """Run the experiment file ``path``; (exit status, stderr, the bag's directory)."""
    result = subprocess.run([str(RUN), str(path), '--no-plots'], capture_output=True,
                            text=True, timeout=timeout)
    runs = sorted((path.parent / 'runs').glob('*/'))
    bag = None
    if runs:
        bag = next((d for d in runs[-1].iterdir() if d.is_dir() and d.name != 'logs'), None)
    return result.returncode, result.stdout + result.stderr, bag


def _real_time_copy(tmp_path, name, duration_s, pace='max', **section):
    return experiment_copy(tmp_path, name, duration_s=duration_s, pace=pace,
                           report_window_s=[0.0, duration_s],
                           output_dir=str(tmp_path / 'runs'), **section)


@pytest.mark.nodes
@pytest.mark.parametrize('name', ['circle_mvstc',
                                  pytest.param('circle_pid', marks=pytest.mark.long)])
def test_if_the_circle_runs_through_the_loop_node_then_the_recording_equals_lockstep(
        tmp_path, name):
    """MVSTC (its model switches on the way) and the PID, 0.3 s of the circle at pace max:
    every step's truth, measurement and drive in the recorded blocks equal the lockstep run
    of the same file bit for bit (pos_simulation's, which equals the nodes' bit for bit:
    test_experiment, test_hostile), the diagnostics hold the reference each step aimed at,
    and the blocks carry no deadline fields (pace max has no deadlines)."""
    duration = 0.3
    path = _real_time_copy(tmp_path, name, duration)
    # Blocks of 100 steps everywhere: the loop's record (a ring of 16 blocks, 1600 steps)
    # wraps within the run; the loop node's own parameters from a nodes.loop entry.
    document = yaml.safe_load(path.read_text())
    nodes = document['experiment']['nodes']
    for role in ('plant', 'controller'):
        nodes[role]['parameters'] = {'chunk_steps': 100}
    nodes['loop'] = {'package': 'pos_realtime', 'executable': 'loop_node',
                     'parameters': {'block_steps': 100}}
    path.write_text(yaml.safe_dump(document))
    code, output, bag = _run(path)
    assert code == 0, output
    signals = read_signals(bag)
    lockstep = run_experiment(load_experiment(experiment_copy(tmp_path, name)), duration)
    steps = lockstep.data.steps
    assert len(steps) == 3000
    np.testing.assert_array_equal(signals.truth.steps, steps)
    np.testing.assert_array_equal(signals.truth['theta'], lockstep.data.truth_rad)
    np.testing.assert_array_equal(signals.measurement['measured'], lockstep.data.measured_rad)
    np.testing.assert_array_equal(signals.command['u'], lockstep.data.u_v)
    diagnostics = signals.diagnostics
    np.testing.assert_array_equal(diagnostics.steps, steps)     # every step (the default)
    np.testing.assert_array_equal(diagnostics['reference'][:-1],
                                  lockstep.data.reference_rad[1:len(steps)])
    np.testing.assert_array_equal(diagnostics['measured'], lockstep.data.measured_rad)
    assert diagnostics['parameters'].shape[1] == (18 if name == 'circle_mvstc' else 0)
    assert len(signals.deadline) == 0
    summary = summarize(load_run(bag), (0.0, duration))
    assert summary.deadline is None
    assert 0 < summary.paced_wall_s < 30 and summary.paced_start_delay_s >= 0
    assert 'paced_wall_s' in summary.as_dict() and 'deadline' not in summary.as_dict()
    assert signals.finished['/loop'].step == 3000
    assert signals.topic_counts['/pos/plant/samples'] == 30


@pytest.mark.nodes
def test_if_the_trajectory_dies_mid_run_then_the_loop_holds_then_ramps_to_zero_and_says_why(
        tmp_path):
    """At pace realtime the trajectory node is killed (SIGKILL) 0.3 s into a circle whose
    lookahead is 0.1 s: the loop holds the last setpoint for ``reference_hold_s`` (0.05 s),
    then trips ``reference_watchdog``; the drive ramps to 0 V over the shaped ramp
    (safety.ramp_s), the bag holds it; the orchestrator waits for that safe stop, then ends
    the run with one line naming the dead node and status 1, no node left behind. The
    circle is 30 s long so that the kill lands mid-run however late this test sees the
    loop's first log line on a loaded machine (the run ends at the trip)."""
    path = _real_time_copy(tmp_path, 'circle_pid', 30.0, pace='realtime', stall_timeout_s=5.0)
    document = yaml.safe_load(path.read_text())
    document['experiment']['nodes']['trajectory']['parameters'] = {'lookahead_steps': 1000}
    # A scheduled retune on the way: applied at its step, recorded as the controller records
    # (at a step inside the trajectory's first lookahead, so before any possible hold).
    document['experiment']['nodes']['controller']['parameters'] = {
        'retune_schedule': ['567 pid_x.ki_v_per_rad_s:=2.0e+7']}
    path.write_text(yaml.safe_dump(document))
    orchestrator = subprocess.Popen([str(RUN), str(path), '--no-plots'],
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        trajectory = _wait_for_child(orchestrator.pid, 'trajectory_node', timeout_s=60)
        _wait_for_log(tmp_path, 'the reference is in: step 0', timeout_s=60)
        time.sleep(0.3)
        os.kill(trajectory, 9)
        stdout, stderr = orchestrator.communicate(timeout=120)
    finally:
        if orchestrator.poll() is None:
            orchestrator.kill()
            orchestrator.wait()
    assert orchestrator.returncode != 0
    assert not child_pids(orchestrator.pid)
    runs = sorted((tmp_path / 'runs').glob('*/'))
    bag = next(d for d in runs[-1].iterdir() if d.is_dir() and d.name != 'logs')
    events = [item.message for item in BagReader(bag).messages(['/pos/events'])]
    change = next(e for e in events if e.code == 'parameter_change')
    assert (change.step, change.source, change.text) == (
        567, '/loop', 'pid_x.ki_v_per_rad_s: 21000000.0 -> 20000000.0')
    assert load_run(bag).parameter_changes == [(567, '/loop', change.text)]
    stops = [e for e in events if e.code == 'safety_stop']
    assert stops, stderr
    stop = stops[0]
    assert SAFETY_CAUSES[5] in stop.text                # reference_watchdog
    # The last hold before the trip (a chunk a moment late is held and taken back too).
    held = [e for e in events if e.code == 'reference_held' and e.step <= stop.step][-1]
    assert 500 <= stop.step - held.step < 550          # 0.05 s, to a hold block of 50
    signals = read_signals(bag)
    u = signals.command['u']
    end = int(signals.command.steps[-1])
    assert np.all(u[-1] == 0.0)
    np.testing.assert_array_equal(signals.command.steps, np.arange(end + 1))
    # The shaped ramp: 1 ms (10 steps) of a smooth ramp through the ZVD shaper of the 710 Hz
    # mode (two half periods, 14 steps): done within 25 steps of the trip, each step's
    # change at most the smooth ramp's steepest (pi/2 / 10) times the shaper's largest
    # impulse (1/2) of the drive at the trip: 0.0785 of it.
    ramp = u[stop.step - 1:end + 1]
    assert end - stop.step <= 25
    assert np.all(np.max(np.abs(np.diff(ramp, axis=0)), axis=0)
                  <= 0.0786 * np.abs(u[stop.step - 1]))
    lines = [line for line in stderr.splitlines() if line.startswith('run_experiment:')]
    assert len(lines) == 1 and "FAILED: node 'trajectory'" in lines[0], stderr


@pytest.mark.nodes
@pytest.mark.long
def test_if_the_loop_stalls_longer_than_allowed_then_it_trips_missed_deadlines(tmp_path):
    """One block made late by injection: at pace realtime the loop thread stalls 0.2 s
    before step 3000 (``fault_injection.stall_*``), so 2,000 steps are due meanwhile, more
    than ``max_missed_in_row`` (1000): the safety step trips ``missed_deadlines`` at the
    step after the 1001st in a row, the drive ramps to 0 V at the shaped ramp's bounded
    rate, the recording holds the late steps (lateness, missed) and the run ends with one
    safety-stop line and status 1."""
    path = _real_time_copy(tmp_path, 'circle_pid', 1.0, pace='realtime')
    document = yaml.safe_load(path.read_text())
    document['experiment']['nodes']['loop'] = {
        'package': 'pos_realtime', 'executable': 'loop_node',
        'parameters': {'fault_injection.stall_at_step': 3000, 'fault_injection.stall_s': 0.2,
                       'max_missed_in_row': 1000}}
    path.write_text(yaml.safe_dump(document))
    code, output, bag = _run(path)
    assert code == 1, output
    lines = [line for line in output.splitlines() if line.startswith('run_experiment:')]
    assert len(lines) == 1 and 'SAFETY STOP' in lines[0] and 'missed_deadlines' in lines[0], \
        output
    events = [item.message for item in BagReader(bag).messages(['/pos/events'])]
    (fault,) = [e for e in events if e.code == 'fault_injected']
    assert fault.step == 3000
    stop = next(e for e in events if e.code == 'safety_stop')
    assert SAFETY_CAUSES[6] in stop.text                     # missed_deadlines
    signals = read_signals(bag)
    deadline = signals.deadline
    missed = deadline['missed'][:stop.step, 0] != 0
    assert missed[3000:].all()                              # every step due in the stall
    # Tripped by the kernel at the step after the one whose run of missed steps (from the
    # run's first, at the stall or just before it) became longer than 1000.
    first = np.flatnonzero(~missed[:3000])[-1] + 1
    assert 2900 < first <= 3000 and stop.step == first + 1001, (first, stop.step)
    u = signals.command['u']
    end = int(signals.command.steps[-1])
    assert np.all(u[-1] == 0.0) and end - stop.step <= 25
    ramp = u[stop.step - 1:end + 1]
    assert np.all(np.max(np.abs(np.diff(ramp, axis=0)), axis=0)
                  <= 0.0786 * np.abs(u[stop.step - 1]))


def test_if_a_chunk_comes_for_rows_already_in_then_only_its_new_rows_are_taken():
    """The loop node's reference: rows below the available end, and the setpoints the loop
    holds, are never written again (the running block reads them); a chunk's other rows are
    taken (ROS-free: the executor's callback on a stand-in for the node)."""
    filled = np.zeros(13, dtype=bool)
    node = SimpleNamespace(reference=np.zeros((13, 2)), _loop_over=False, run_token=5,
                           total_steps=12, _filled=filled, _filled_behind=ReleaseBehind(filled),
                           _available=0, _held_until=0, _lock=threading.Lock(),
                           _wake=threading.Event(), _done=0, _timing=new_timing())

    def chunk(start, values):
        return ReferenceChunk(run_token=5, start_step=start, theta_x_rad=values,
                              theta_y_rad=[-v for v in values])
    LoopNode._on_reference(node, chunk(0, [1e-6 * k for k in range(6)]))
    assert node._available == 6
    LoopNode._on_reference(node, chunk(3, [9e-6] * 5))          # rows 3-7: 6 and 7 are new
    assert node._available == 8
    np.testing.assert_array_equal(node.reference[:8, 0],
                                  [1e-6 * k for k in range(6)] + [9e-6] * 2)
    np.testing.assert_array_equal(node.reference[:8, 1], -node.reference[:8, 0])
    before = node.reference.copy()
    LoopNode._on_reference(node, chunk(2, [7e-6] * 4))           # all in already
    np.testing.assert_array_equal(node.reference, before)
    assert node._available == 8
    # The reference ran dry at step 7: the loop holds r(7) in rows 8-9 (as its hold block
    # does, under the lock); a chunk from row 8 then gives rows 10 on.
    node._held_until = 10
    node.reference[8:10] = node.reference[7]
    LoopNode._on_reference(node, chunk(8, [5e-6] * 4))
    np.testing.assert_array_equal(node.reference[8:12, 0], [9e-6, 9e-6, 5e-6, 5e-6])
    assert node._available == 12
    LoopNode._on_reference(node, chunk(11, [8e-6] * 5))          # beyond the run: cut
    assert node._available == 13 and node.reference[12, 0] == 8e-6
    assert node._timing[TIMING_AVAILABLE] == 13          # what the running kernel reads


def test_if_missed_steps_are_counted_step_by_step_then_the_runs_join():
    """The kernels' missed-run count (RUN in the shared slots, carried across calls, so
    however a run is cut into calls): after each step it is the length of the run of
    missed steps ending there, its largest the array's longest run, and it says "too long"
    exactly at the steps whose run is longer than MAX_IN_ROW."""
    count = _missed_too_long.py_func
    flags = np.array([1, 1, 0, 1, 1, 1], dtype=bool)
    rng = np.random.default_rng(7)
    for _ in range(50):
        run = rng.random(400) < rng.uniform(0.05, 0.95)
        timing = new_timing()
        timing[TIMING_MAX_IN_ROW] = limit = int(rng.integers(1, 6))
        runs, too_long = [], []
        for k in range(len(run)):
            too_long.append(count(k, timing, run))
            runs.append(int(timing[TIMING_RUN]))
        assert max(runs) == longest_run(run)
        assert too_long == [r > limit for r in runs]
        assert all(r == (runs[k - 1] + 1 if k and run[k] else int(run[k]))
                   for k, r in enumerate(runs))
    stats = deadline_stats(np.array([0, 10_000, 20_000, 300_000]), flags[:4])
    assert stats.longest_missed_run == 2 and stats.missed == 3
    assert stats.max_late_us == 300.0


@pytest.mark.parametrize('pace', ['slow', 0, -1.0, True, float('inf')])
def test_if_the_pace_is_bad_then_the_experiment_is_refused_in_one_line(tmp_path, pace):
    path = experiment_copy(tmp_path, 'circle_mvstc', pace=pace)
    with pytest.raises(ExperimentConfigError) as error:
        load_experiment(path)
    assert 'pace = ' in str(error.value) and "'realtime', 'max'" in str(error.value)
    assert '\n' not in str(error.value)


def test_if_the_realtime_circle_is_loaded_then_it_is_the_lockstep_circle_at_pace_realtime():
    realtime = load_experiment(ROOT / 'config/experiments/circle_mvstc_realtime.yaml')
    lockstep = load_experiment(ROOT / 'config/experiments/circle_mvstc.yaml')
    assert realtime.pace == 'realtime' and lockstep.pace is None
    for field in ('duration_s', 'sample_period_s', 'seed', 'report_window_s', 'metrics'):
        assert getattr(realtime, field) == getattr(lockstep, field)
    for role in lockstep.nodes:
        assert realtime.nodes[role].params_files == lockstep.nodes[role].params_files


@pytest.mark.nodes
@pytest.mark.long
def test_if_the_realtime_circle_runs_then_it_takes_4_s_and_equals_the_lockstep_nodes_bag(
        tmp_path):
    """The issue's acceptance: circle_mvstc at pace realtime (make run
    EXPERIMENT=config/experiments/circle_mvstc_realtime.yaml) and circle_mvstc in lockstep
    through the plant and controller nodes: every recorded column equal bit for bit, the
    summaries' metrics equal, the paced run 4.0 s ± 1 % of wall time."""
    bags = {}
    for name in ('circle_mvstc_realtime', 'circle_mvstc'):
        directory = tmp_path / name
        directory.mkdir()
        path = experiment_copy(directory, name, output_dir=str(directory / 'runs'))
        code, output, bags[name] = _run(path, timeout=600)
        assert code == 0, output
    realtime, lockstep = (read_signals(bags[n]) for n in ('circle_mvstc_realtime',
                                                           'circle_mvstc'))
    for table in ('truth', 'measurement', 'command', 'diagnostics'):
        ours, theirs = getattr(realtime, table), getattr(lockstep, table)
        np.testing.assert_array_equal(ours.steps, theirs.steps)
        assert set(ours.columns) == set(theirs.columns)
        for column in theirs.columns:
            np.testing.assert_array_equal(ours[column], theirs[column], err_msg=column)
    summaries = {n: summarize(load_run(b), (1.0, 4.0)) for n, b in bags.items()}
    assert summaries['circle_mvstc_realtime'].errors == summaries['circle_mvstc'].errors
    assert summaries['circle_mvstc_realtime'].paced_wall_s == pytest.approx(4.0, rel=0.01)
    assert summaries['circle_mvstc_realtime'].deadline.steps == 40000
    assert summaries['circle_mvstc'].deadline is None




def _wait_for_child(pid: int, name: str, timeout_s: float) -> int:

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for child in child_pids(pid):
            try:
                command = Path(f'/proc/{child}/cmdline').read_bytes()
            except OSError:
                continue
            if name.encode() in command:
                return child
        time.sleep(0.05)
    raise AssertionError(f'no {name} process under {pid} within {timeout_s} s')


def _wait_for_log(tmp_path: Path, text: str, timeout_s: float) -> None:

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for log in (tmp_path / 'runs').glob('*/logs/loop.log'):
            if text in log.read_text(errors='replace'):
                return
        time.sleep(0.02)
    raise AssertionError(f'the loop node did not log {text!r} within {timeout_s} s')
