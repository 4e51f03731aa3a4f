"""The remote stage behind the loop node, through real processes: the orchestrator starts the
``remote_stage`` process beside the loop node (``stage: remote`` in ``nodes.loop``'s
parameters), the trajectory node and the recorder; faults injected at the stage.

- the stage dies mid-run → the loop's link watchdog trips ``link_loss`` at the step whose
  sample never came, the shaped ramp takes the drive to 0 V (from the bag), one line, status
  1, no process left (default tier);
- the loop node is killed → the stage's OWN watchdog ramps its drive to 0 V at its bounded
  rate (from the stage's report, written when the orchestrator stops it);
- the stage's samples delayed 2 ms for a burst → those steps are missed, the run rides
  through (a delay below the link's timeout is a late step, not a lost link);
- 5 % of the commands dropped → ``link_loss`` at the end of the first window that lost more
  than 1 %, the ramp to 0 V from the bag.

No timed assertion: the steps are the stage's clock's, the faults are injected at known
steps; the link's timeout in these runs is long (0.1 s) so that a loaded machine's stall
does not trip it before the fault; the runs are at pace 0.1 (:data:`PACE`).
"""

import os
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from harness import child_pids, executable, experiment_copy
from pos_analysis.signals import read_signals
from pos_recording.bag import BagReader

RUN = executable('pos_experiment', 'run_experiment')
TS = 1e-4


PACE = 0.1
"""The runs' pace: the stage's clock at 1 ms a period (Ts = 0.1 ms simulated). At real time
the Python stage process itself falls milliseconds behind its clock on this shared 2-core
VM under load (its own lateness, docs/realtime.md), and the PID over a stage that late is
unstable: the tilt envelope, not the link, would stop the runs."""


def _remote_copy(tmp_path, duration_s, **loop_parameters):
    path = experiment_copy(tmp_path, 'circle_pid', duration_s=duration_s, pace=PACE,
                           report_window_s=[0.0, duration_s], output_dir=str(tmp_path / 'runs'),
                           stall_timeout_s=10.0)
    document = yaml.safe_load(path.read_text())
    # The safety step's checks on the readings off: the PID is unstable with a sample of
    # delay it was not told of (docs/safety.md), and the stage process, late on this loaded
    # machine, gives it one now and then; the envelope would then stop the run before the
    # fault under test. A trip from outside (link_loss) takes the shaped ramp all the same.
    document['experiment']['nodes']['controller']['parameters'] = {'safety.enabled': False}
    document['experiment']['nodes']['loop'] = {
        'package': 'pos_realtime', 'executable': 'loop_node',
        'parameters': {'stage': 'remote', 'remote.timeout_s': 0.1, **loop_parameters}}
    path.write_text(yaml.safe_dump(document))
    return path


class _Run:
    """The orchestrator on ``path`` as a process; the PIDs of its children seen while it
    ran (to check that none is left)."""

    def __init__(self, path: Path):
        self.process = subprocess.Popen([str(RUN), str(path), '--no-plots'],
                                        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                        text=True)
        self.children = set()
        self.run_dir = None

    def child(self, name: str, timeout_s: float = 60) -> int:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for pid in child_pids(self.process.pid):
                self.children.add(pid)
                try:
                    argv = Path(f'/proc/{pid}/cmdline').read_bytes().split(b'\0')
                except OSError:
                    continue
                if any(Path(arg.decode(errors='replace')).name == name for arg in argv):
                    return pid
            time.sleep(0.05)
        raise AssertionError(f'no {name} process under {self.process.pid} in {timeout_s} s')

    def finish(self, timeout_s: float = 180):
        try:
            stdout, stderr = self.process.communicate(timeout=timeout_s)
        finally:
            if self.process.poll() is None:
                self.process.kill()
                self.process.wait()
        return self.process.returncode, stdout + stderr

    def left(self):
        """Children seen that still exist."""
        return [pid for pid in self.children if Path(f'/proc/{pid}').exists()]


def _bag(tmp_path):
    run_dir = sorted((tmp_path / 'runs').glob('*/'))[-1]
    return run_dir, next(d for d in run_dir.iterdir() if d.is_dir() and d.name != 'logs')


def _events(bag):
    return [item.message for item in BagReader(bag).messages(['/pos/events'])]


def _one_line(output):
    lines = [line for line in output.splitlines() if line.startswith('run_experiment:')]
    assert len(lines) == 1, output
    return lines[0]


def _assert_shaped_ramp_to_zero(bag, trip_step):
    """The drive from the bag: at 0 V within 25 steps of the trip (the shaped ramp of 1 ms
    through the ZVD shaper of the 710 Hz mode), each step's change at most 0.0786 of the
    drive at the trip (test_loop_node's bound), every step recorded."""
    signals = read_signals(bag)
    u = signals.command['u']
    end = int(signals.command.steps[-1])
    np.testing.assert_array_equal(signals.command.steps, np.arange(end + 1))
    assert np.all(u[-1] == 0.0) and end - trip_step <= 25
    ramp = u[trip_step - 1:end + 1]
    assert np.all(np.max(np.abs(np.diff(ramp, axis=0)), axis=0)
                  <= 0.0786 * np.abs(u[trip_step - 1]) + 1e-15)
    return signals


@pytest.mark.nodes
def test_if_the_remote_stage_dies_mid_run_then_the_loop_trips_link_loss_and_ramps_to_zero(
        tmp_path):
    """The stage process ends abruptly (``remote.stage.die_at_step``, as a crash) at step
    1000 of its clock, before it sends that step's sample: the loop waits for the next one
    for ``remote.timeout_s``, trips ``link_loss`` at that step and goes on on the stage's
    clock without it while its shaped ramp takes the drive to 0 V."""
    run = _Run(_remote_copy(tmp_path, 2.0, **{'remote.stage.die_at_step': 1000}))
    stage = run.child('remote_stage')
    run.child('loop_node')
    code, output = run.finish()
    assert code == 1, output
    line = _one_line(output)
    assert 'SAFETY STOP' in line and 'link_loss' in line, output
    assert not run.left() and stage in run.children
    run_dir, bag = _bag(tmp_path)
    events = _events(bag)
    (lost,) = [e for e in events if e.code == 'link_lost']
    stop = next(e for e in events if e.code == 'safety_stop')
    # At the step after the last sample the stage sent: 1000, or before it when the stage,
    # late, was catching up several steps at once when it died (it sends the newest only).
    assert 'link_loss' in stop.text and 500 < stop.step <= 1000
    assert f'no sample for step {stop.step} within 0.1 s of its deadline' in lost.text
    signals = _assert_shaped_ramp_to_zero(bag, stop.step)
    missed = signals.deadline['missed'][:, 0] != 0
    assert missed[stop.step:].all()                     # no sample after the crash
    assert 'listening on 127.0.0.1:' in (run_dir / 'logs' / 'remote_stage.log').read_text()


@pytest.mark.nodes
@pytest.mark.long
def test_if_the_loop_node_is_killed_then_the_stages_own_watchdog_ramps_it_to_zero(tmp_path):
    """SIGKILL to the loop node mid-run: no more commands; the stage's own link watchdog
    (``remote.stage.link_timeout_s`` 0.05 s) trips and ramps the drive it held to 0 V at
    ``remote.stage.ramp_v_per_s`` per second, then holds 0 V; the orchestrator stops the
    stage after that time, and its report (``logs/remote_stage.npz``) shows it."""
    ramp_v_per_s, link_timeout_s = 200.0, 0.05
    run = _Run(_remote_copy(tmp_path, 30.0, **{'remote.stage.ramp_v_per_s': ramp_v_per_s,
                                               'remote.stage.link_timeout_s': link_timeout_s}))
    run.child('remote_stage')
    loop = run.child('loop_node')
    deadline = time.monotonic() + 60
    while not any('the reference is in: step 0' in log.read_text(errors='replace')
                  for log in (tmp_path / 'runs').glob('*/logs/loop.log')):
        assert time.monotonic() < deadline, 'the loop did not start'
        time.sleep(0.02)
    time.sleep(0.3)
    os.kill(loop, 9)
    code, output = run.finish()
    assert code != 0 and "FAILED: node 'loop'" in _one_line(output), output
    assert not run.left()
    run_dir, _ = _bag(tmp_path)
    record = np.load(run_dir / 'logs' / 'remote_stage.npz')
    drive, commands = record['drive_v'], record['commands_so_far']
    trip = int(record['watchdog_step'])
    last = int(np.argmax(commands == commands[-1]))     # the step the last command was taken
    assert 0 < last < trip
    # Not before the timeout (counted from the first sample left unanswered, to the step
    # whose wake-up saw it passed: its stage periods are TS / PACE of wall time, less one
    # for a wake-up late into the next period).
    assert trip - last >= link_timeout_s / (TS / PACE) - 2
    assert np.abs(drive[trip - 1]).max() > 0.01         # the loop was driving it
    change = ramp_v_per_s * TS
    after = drive[trip:]
    steps = np.abs(np.diff(np.vstack([drive[trip - 1], after]), axis=0))
    assert np.all(steps <= change + 1e-12)
    ramp_steps = int(np.ceil(np.abs(drive[trip - 1]).max() / change - 1e-9))
    assert not after[ramp_steps:].any()                 # at 0 V from then on
    stop = int(record['stop_step'])
    assert stop == -1 or stop > trip + ramp_steps       # the stop found it at 0 V


@pytest.mark.nodes
@pytest.mark.long
def test_if_the_stages_samples_are_delayed_2_ms_then_the_steps_are_missed_and_it_rides_through(
        tmp_path):
    """The samples of stage steps 1500-1504 held back 2 ms of the stage's time (20 periods:
    20 ms of wall time at pace 0.1; those behind them queue): the loop gets none of steps
    1500-1519 within its period, so each is missed; 2 ms is below
    the link's timeout and 20 missed steps below ``max_missed_in_row``, so the run ends
    normally, its drive never cut. (In the middle of a block: at a block's end, step 1000,
    the loop node publishes and the stage, on the normal scheduler, was woken 1.6-2.6 ms
    late there in three runs of four, and once late enough to skip the burst's steps, whose
    samples were then never sent.)"""
    run = _Run(_remote_copy(tmp_path, 0.5, **{'remote.stage.delay_ms': 2.0 / PACE,
                                              'remote.stage.delay_at_step': 1500,
                                              'remote.stage.delay_steps': 5}))
    code, output = run.finish()
    assert code == 0, output
    assert not run.left()
    _, bag = _bag(tmp_path)
    signals = read_signals(bag)
    missed = signals.deadline['missed'][:, 0] != 0
    assert missed[1500:1520].all() and len(missed) == 5000
    assert not [e for e in _events(bag) if e.code in ('safety_stop', 'link_lost')]


@pytest.mark.nodes
@pytest.mark.long
def test_if_the_stage_drops_5_percent_of_the_commands_then_the_loop_trips_link_loss(tmp_path):
    """The stage drops 5 % of the commands (a seeded draw): in the first window (1000
    steps) far more than the 1 % allowed do not reach it, so the loop trips ``link_loss`` at
    step 1000 and ramps the drive to 0 V."""
    run = _Run(_remote_copy(tmp_path, 1.0, **{'remote.stage.drop_fraction': 0.05,
                                              'remote.stage.fault_seed': 11}))
    code, output = run.finish()
    assert code == 1, output
    line = _one_line(output)
    assert 'SAFETY STOP' in line and 'link_loss' in line, output
    assert not run.left()
    _, bag = _bag(tmp_path)
    events = _events(bag)
    (lost,) = [e for e in events if e.code == 'link_lost']
    assert ('commands of the last 1000 steps did not reach the stage (allowed 1.00%) at step '
            '1000' in lost.text)
    stop = next(e for e in events if e.code == 'safety_stop')
    assert stop.step == 1000
    _assert_shaped_ramp_to_zero(bag, stop.step)


@pytest.mark.parametrize('pace, parameters, message', [
    ('max', {}, "parameter 'stage' = 'remote': runs at a pace ('realtime' or a factor), not "
                "'max'"),
    (0.1, {'remote.stage.drop_fraction': 2.0},
     "'remote.stage.drop_fraction' = 2.0"),
    (0.1, {'remote.stage.link_timeout_s': 0.0},
     "'remote.stage.link_timeout_s' = 0.0"),
])
def test_if_the_remote_stage_is_asked_for_badly_then_the_experiment_is_refused_in_one_line(
        tmp_path, pace, parameters, message):
    """Refused before any process starts (the orchestrator's construction), one line naming
    the parameter, the value and what is allowed."""
    from pos_experiment.orchestrator import Orchestrator
    from pos_simulation.errors import ExperimentConfigError
    from pos_simulation.experiment import load_experiment
    path = _remote_copy(tmp_path, 0.1, **parameters)
    document = yaml.safe_load(path.read_text())
    document['experiment']['pace'] = pace
    path.write_text(yaml.safe_dump(document))
    with pytest.raises(ExperimentConfigError) as error:
        Orchestrator(load_experiment(path), progress=None)
    assert message in str(error.value) and '\n' not in str(error.value), str(error.value)
    assert not (tmp_path / 'runs').exists()
