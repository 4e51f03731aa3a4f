"""End to end through the orchestrator: separate node processes, lockstep, MCAP, summary."""

import math
import os
import re
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from harness import ROOT, child_pids, executable
from pos_analysis.signals import read_signals
from pos_common.topics import RECORDED_TOPICS
from pos_simulation.experiment import load_experiment
from pos_simulation.simulation import simulate_experiment
from pos_recording.bag import BagReader

RUN = executable('pos_experiment', 'run_experiment')
SUMMARIZE = executable('pos_analysis', 'summarize')


def _experiment(tmp_path: Path, duration_s: float, window, stall_timeout_s: float = 10.0,
                namespace: str = '', seed: int = 1, publish_clock: bool = True,
                **changes) -> Path:
    document = yaml.safe_load((ROOT / 'config/experiments/circle_pid.yaml').read_text())
    section = document['experiment']
    section.update(duration_s=duration_s, report_window_s=list(window),
                   output_dir=str(tmp_path / 'runs'), stall_timeout_s=stall_timeout_s,
                   seed=seed)
    if namespace:
        section.update(namespace=namespace, publish_clock=publish_clock)
    for node in section["nodes"].values():
        node['params_file'] = str(ROOT / node['params_file'])
    for role, params_file in changes.items():
        section['nodes'][role]['params_file'] = str(params_file)
    path = tmp_path / 'experiment.yaml'
    path.write_text(yaml.safe_dump(document))
    return path




def _growing_bag(runs: Path, size_bytes: int, deadline: float, orchestrator=None) -> Path:
    """The run's first MCAP file once it holds more than ``size_bytes`` (steps are flowing),
    or the last one seen when ``deadline`` (monotonic time) passes; an ``orchestrator``
    (Popen) that ends before that fails the test with its output (the run ended before the
    fault the test means to inject)."""
    bag = None
    while time.monotonic() < deadline:
        if orchestrator is not None and orchestrator.poll() is not None:
            stdout, stderr = orchestrator.communicate()
            pytest.fail(f'the run ended (status {orchestrator.returncode}) before its bag '
                        f'grew past {size_bytes} bytes: {stdout}{stderr}')
        bags = list(runs.glob('*/circle_pid/circle_pid_0.mcap'))
        bag = bags[0] if bags else None
        if bag is not None and bag.stat().st_size > size_bytes:
            break
        time.sleep(0.1)
    return bag


def _cmdline(pid: int) -> bytes:
    """The command line of ``pid``; empty if it ended since it was listed (a short-lived
    child of the orchestrator's, or one ending as the test looks)."""
    try:
        return Path(f'/proc/{pid}/cmdline').read_bytes()
    except OSError:
        return b''


def _alive(pid: int) -> bool:
    try:
        state = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0]
    except OSError:
        return False
    return state != 'Z'


def test_if_two_namespaced_circles_run_at_once_then_each_bag_holds_its_own_run_exactly(
        harness, tmp_path):
    """Two experiments on one graph at the same time, under /stage_a (publishing /clock) and
    /stage_b (not: /clock is global), stage_b's controller started by hand as if on another
    host (``external``, joined by the run token both were given; without one to share, the
    run is refused in one line). Each completes with the numbers it has alone (the ROS-free
    loop's, bit for bit, which equal a lone run's: test_hostile.py), holds nothing of the
    other (every topic under its namespace, no foreign message) and exactly one sample per
    step, read by rosbags; the printed summary equals errors recomputed from the
    rosbags-decoded values, and ``summarize`` maps the names back. The external controller's
    process is left running by its run."""
    runs = {}
    token = {'POS_RUN_TOKEN': '424242'}
    for namespace, seed, clock in (('/stage_a', 3, True), ('stage_b', 4, False)):
        directory = tmp_path / namespace.strip('/')
        directory.mkdir()
        # The shipped stall timeout (10 s), not the fault tests' 5: two runs at once on a
        # loaded 2-core machine once sat 5 s at step 0 and were aborted.
        path = _experiment(directory, 0.3, (0.1, 0.3), stall_timeout_s=10.0,
                           namespace=namespace, seed=seed, publish_clock=clock)
        environment = dict(os.environ)
        if not clock:
            document = yaml.safe_load(path.read_text())
            document['experiment']['nodes']['controller']['external'] = True
            path.write_text(yaml.safe_dump(document))
            refused = subprocess.run([str(RUN), str(path), '--quiet', '--no-plots'],
                                     capture_output=True, text=True, timeout=120)
            assert refused.returncode == 2 and not (directory / 'runs').exists()
            assert refused.stderr.count('\n') == 1
            assert 'nodes.controller is external: set POS_RUN_TOKEN' in refused.stderr
            controller = harness.start('pos_controller', 'controller_node', args=[
                '--ros-args', '-r', '__node:=controller', '-r', '__ns:=/stage_b',
                '--params-file', str(ROOT / 'config/controller_pid.yaml')],
                environment=token)
            environment.update(token)
        runs['/' + namespace.strip('/')] = (path, directory, clock, subprocess.Popen(
            [str(RUN), str(path), '--quiet', '--no-plots'], stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT, text=True, env=environment))
    try:
        outputs = {ns: run[3].communicate(timeout=300)[0] for ns, run in runs.items()}
    finally:
        for *_, process in runs.values():
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
                process.wait(timeout=30)
    assert controller.process.poll() is None, controller.log()  # not its run's to stop
    assert harness.stop(controller) == 0
    typestore = get_typestore(Stores.ROS2_JAZZY)
    for namespace, (path, directory, clock, process) in runs.items():
        output = outputs[namespace]
        assert process.returncode == 0, output
        assert 'complete' in output and 'FOREIGN' not in output, output
        bag_dir = next((directory / 'runs').glob('circle_pid-*/circle_pid'))
        truth, reference, commands = {}, {}, []
        with AnyReader([bag_dir], default_typestore=typestore) as reader:
            counts = {c.topic: c.msgcount for c in reader.connections}
            assert all(topic.startswith(namespace + '/pos/') or topic == '/clock'
                       for topic in counts), counts
            assert counts[f'{namespace}/pos/plant/samples'] == 3
            assert counts[f'{namespace}/pos/controller/samples'] == 3
            assert counts.get('/clock', 0) == (300 if clock else 0)    # every 10th step
            for connection, _, raw in reader.messages():
                message = reader.deserialize(raw, connection.msgtype)
                topic = connection.topic.removeprefix(namespace)
                if topic == '/pos/plant/samples':
                    for i, xy in enumerate(zip(message.theta_x_rad, message.theta_y_rad,
                                               strict=True)):
                        assert message.start_step + i not in truth
                        truth[message.start_step + i] = xy
                elif topic == '/pos/controller/samples':
                    commands.extend(range(message.start_step,
                                          message.start_step + len(message.u_x_v)))
                elif topic == '/pos/reference':
                    for i, xy in enumerate(zip(message.theta_x_rad, message.theta_y_rad,
                                               strict=True)):
                        reference[message.start_step + i] = xy
        assert sorted(truth) == list(range(3000)) and commands == list(range(3000))
        # The reference is the circle of Eq. 38.
        assert reference[2500] == pytest.approx((600e-6 * math.sin(2 * math.pi * 0.25),
                                                 600e-6 * math.cos(2 * math.pi * 0.25)),
                                                abs=1e-15)
        data, _ = simulate_experiment(load_experiment(path))
        np.testing.assert_array_equal(np.array([truth[k] for k in range(3000)]),
                                      data.truth_rad)
        signals = read_signals(bag_dir)
        assert not signals.foreign
        assert (signals.run_token == 424242) == (not clock)
        np.testing.assert_array_equal(signals.command['u'], data.u_v)
        # The printed summary equals errors recomputed here from the rosbags-decoded values.
        steps = np.arange(1000, 3000)
        error = np.array([truth[k] for k in steps]) - np.array([reference[k] for k in steps])
        printed = re.findall(r'theta_([xy]) +max \|e\| = +([\d.]+) urad +rms = +([\d.]+)',
                             output)
        assert len(printed) == 2
        for axis, max_text, rms_text in printed:
            column = 'xy'.index(axis)
            assert float(max_text) == pytest.approx(
                np.max(np.abs(error[:, column])) / 1e-6, abs=1e-3)
            assert float(rms_text) == pytest.approx(
                np.sqrt(np.mean(error[:, column]**2)) / 1e-6, abs=1e-3)
        # mcap-ros2-support decodes every message of the same file, under the suite's names.
        decoded = [item.topic for item in BagReader(bag_dir).messages()]
        assert len(decoded) == sum(counts.values())
        assert {topic for topic in decoded if topic != '/clock'} <= set(RECORDED_TOPICS)
        assert (bag_dir.parent / 'summary.yaml').is_file()
        summarized = subprocess.run([str(SUMMARIZE), str(bag_dir)], capture_output=True,
                                    text=True, timeout=120)
        assert summarized.returncode == 0, summarized.stderr
        assert re.findall(r'theta_[xy] .*', summarized.stdout) == re.findall(
            r'theta_[xy] .*', output)


@pytest.mark.parametrize('number, code', [(signal.SIGINT, 130), (signal.SIGTERM, 143)],
                         ids=['sigint', 'sigterm'])
def test_if_the_orchestrator_is_interrupted_then_it_stops_the_nodes_and_exits_128_plus_signal(
        tmp_path, number, code):
    """Ctrl-C (SIGINT) and SIGTERM: the nodes stopped, the bag closed and readable, and the
    exit status a shell expects (130, 143) — also when the signal comes again, 10 ms later
    and once more while the nodes are being stopped (each node is in a process group of
    its own: one the orchestrator does not stop runs on)."""
    experiment = _experiment(tmp_path, 30.0, (0.1, 30.0))
    orchestrator = subprocess.Popen([str(RUN), str(experiment), '--quiet', '--no-plots'],
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    runs = tmp_path / 'runs'
    children = []
    try:
        _growing_bag(runs, 300_000, time.monotonic() + 120, orchestrator)
        children = child_pids(orchestrator.pid)
        (recorder,) = [pid for pid in children if b'recorder_node' in _cmdline(pid)]
        orchestrator.send_signal(number)
        time.sleep(0.01)
        orchestrator.send_signal(number)
        # The recorder is stopped first: once it has exited, the others are being stopped.
        deadline = time.monotonic() + 60
        while _alive(recorder) and time.monotonic() < deadline:
            time.sleep(0.001)
        orchestrator.send_signal(number)
        _, stderr = orchestrator.communicate(timeout=90)
    finally:
        if orchestrator.poll() is None:
            orchestrator.kill()
            orchestrator.wait()
        left = [pid for pid in children if _alive(pid)]
        for pid in left:                     # never leave them running after the test
            os.kill(pid, signal.SIGKILL)
    assert len(children) == 4 and not left, (left, stderr)
    assert orchestrator.returncode == code, stderr
    assert 'interrupted by the user' in stderr
    bag_dir = next(runs.glob('circle_pid-*/circle_pid'))
    assert len(read_signals(bag_dir).truth.steps) > 0


@pytest.mark.parametrize('fault, expected', [
    (signal.SIGKILL, "node 'controller' (pid"),        # the node died
    (signal.SIGSTOP, "node 'controller' stopped responding"),  # the node hangs
])
def test_if_the_controller_dies_or_hangs_mid_run_then_the_orchestrator_names_it_and_cleans_up(
        tmp_path, fault, expected):
    # A dead node is seen at once (its process ends); a hang only after the stall timeout:
    # the shipped 10 s, since a loaded machine can pause a healthy run for 5 s (seen at
    # step 0, before the fault was injected, with five agents' work on two cores).
    experiment = _experiment(tmp_path, 30.0, (0.1, 30.0))
    orchestrator = subprocess.Popen([str(RUN), str(experiment), '--no-plots'],
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        controller = None
        runs = tmp_path / 'runs'
        while controller is None and time.monotonic() < deadline:
            for pid in child_pids(orchestrator.pid):
                if b'controller_node' in _cmdline(pid):
                    controller = pid
            time.sleep(0.1)
        assert controller is not None, 'controller process never appeared'
        children = child_pids(orchestrator.pid)
        # Wait until steps are flowing (the recording grows), then kill the controller.
        _growing_bag(runs, 600_000, deadline, orchestrator)
        os.kill(controller, fault)
        stdout, stderr = orchestrator.communicate(timeout=90)
    finally:
        if orchestrator.poll() is None:
            orchestrator.kill()
            orchestrator.wait()
    assert orchestrator.returncode == 1
    failure = [line for line in stderr.splitlines() if 'FAILED' in line]
    assert len(failure) == 1 and expected in failure[0], stderr
    assert not [pid for pid in children if _alive(pid)]
    bag_dir = next(runs.glob('circle_pid-*/circle_pid'))
    counts = BagReader(bag_dir).topic_counts()
    steps = read_signals(bag_dir).truth.steps
    assert 0 < len(steps) < 300_000 and np.array_equal(steps, np.arange(len(steps)))
    with AnyReader([bag_dir], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        assert {c.topic: c.msgcount for c in reader.connections}['/pos/plant/samples'] == \
            counts['/pos/plant/samples']


def _with_value(source: Path, tmp_path: Path, key: str, value) -> Path:
    """A copy of the shipped params file ``source`` with one parameter changed."""
    document = yaml.safe_load(source.read_text())
    section = next(iter(document.values()))['ros__parameters']
    section[key] = value
    path = tmp_path / source.name
    path.write_text(yaml.safe_dump(document))
    return path


@pytest.mark.parametrize('role, source, key, value, expected', [
    ('plant', 'plant.yaml', 'sensor_baseline_m', -0.03, "'sensor_baseline_m' = -0.03"),
])
def test_if_a_params_file_has_a_bad_value_then_the_run_stops_with_one_line_and_writes_nothing(
        tmp_path, role, source, key, value, expected):
    """The orchestrator's path for any node refusing its params file (the others already
    started and stopped, the run directory removed); each node's own one-line refusal of
    its bad values is in test_nodes.py (the trajectory's peak beyond the stage range
    there)."""
    bad = _with_value(ROOT / 'config' / source, tmp_path, key, value)
    experiment = _experiment(tmp_path, 0.3, (0.1, 0.3), **{role: bad})
    result = subprocess.run([str(RUN), str(experiment), '--no-plots'], capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 2
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, lines
    assert f"node '{role}'" in lines[0] and expected in lines[0], lines[0]
    assert not list((tmp_path / 'runs').glob('*'))


def test_if_the_recorder_cannot_write_then_the_bag_is_valid_and_the_run_fails_in_one_line(
        tmp_path):
    """A file-size limit put on the recorder mid-run (prlimit RLIMIT_FSIZE; the recorder
    ignores SIGXFSZ, so its writes fail with EFBIG as on a full disk): the recorder says so in
    one line and exits; the orchestrator names it, stops the others and exits 1; the bag
    reads in both readers up to what was written, steps contiguous from 0."""
    import resource
    experiment = _experiment(tmp_path, 30.0, (0.1, 30.0))
    orchestrator = subprocess.Popen([str(RUN), str(experiment), '--quiet', '--no-plots'],
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    runs = tmp_path / 'runs'
    try:
        bag = _growing_bag(runs, 300_000, time.monotonic() + 120, orchestrator)
        children = child_pids(orchestrator.pid)
        (recorder,) = [pid for pid in children if b'recorder_node' in _cmdline(pid)]
        limit = bag.stat().st_size + 200_000
        resource.prlimit(recorder, resource.RLIMIT_FSIZE, (limit, limit))
        _, stderr = orchestrator.communicate(timeout=120)
    finally:
        if orchestrator.poll() is None:
            orchestrator.kill()
            orchestrator.wait()
    assert orchestrator.returncode == 1, stderr
    failure = [line for line in stderr.splitlines() if 'FAILED' in line]
    assert len(failure) == 1 and "node 'recorder'" in failure[0], stderr
    assert 'cannot write (File too large): recording stopped' in failure[0], failure
    assert not [pid for pid in children if _alive(pid)]
    bag_dir = bag.parent
    assert bag.stat().st_size <= limit
    steps = read_signals(bag_dir).truth.steps
    assert len(steps) >= 1000 and np.array_equal(steps, np.arange(len(steps)))
    with AnyReader([bag_dir], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        assert {c.topic: c.msgcount for c in reader.connections}['/pos/plant/samples'] == \
            BagReader(bag_dir).topic_counts()['/pos/plant/samples'] > 0
