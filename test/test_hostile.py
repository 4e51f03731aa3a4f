"""Strangers on the graph during a real run: nothing they publish gets through, nothing they
fail to read holds it back.

A hostile node — named like the controller — publishes, all through the run: commands with
NaN, inf, 1e9 V, the expected step and wrong ones; measurements with NaN; reference chunks;
fake READY, FAILED and start statuses. It cannot know the run's token (random, given by the
orchestrator to the nodes it starts), so the plant, the controller, the members and the
monitor refuse all of it, and its name cannot fool the start gate (which waits for the
members' readers by DDS identity: docs/safety.md). In the same run two foreign processes
read every suite topic with RELIABLE + KEEP_ALL, one taking about 50 messages a second (a
careless debugging script), one never taking anything (a tool stopped in a debugger): with
keep-all writers they held the plant's measurement back until its publish failed (the run
died near step 10,000: the 10,001st publish to a reader that takes nothing is refused,
pos_common.topics); the writers now keep a bounded history. The run is 12,000 steps, 2,000
past that point, so a keep-all writer fails it again (checked by putting one back). The run
finishes, the recording holds every message, and its recorded truth, measurements, commands
and aimed reference equal the ROS-free loop's bit for bit — which also makes every ROS-free
test speak for the nodes — and the rejections are in the bag as events and as counts. Other
tests: the plant's core rejects a non-finite command from the trusted controller itself (the
last valid input applied for that step); fault injection through the nodes; one-off stranger
messages named FOREIGN.
"""

import math
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np

from harness import ROOT, decode_with_rosbags, executable, experiment_copy
from pos_analysis.signals import read_signals
from pos_common.topics import COMMAND, MEASUREMENT, RECORDED_TOPICS, REFERENCE, STATUS, TOPICS
from pos_simulation.experiment import load_experiment
from pos_simulation.simulation import simulate_experiment
from pos_plant_sim.plant import StagePlant, plant_config_from_file
from pos_pointing_msgs.msg import (DriveCommand, ExperimentStatus, ReferenceChunk,
                                   TiltMeasurement)
from pos_recording.bag import BagReader
from pos_trajectory.shapes import Ellipse

RUN = executable('pos_experiment', 'run_experiment')


class Stranger:
    """The hostile publishers, on the harness's node (named like the controller)."""

    def __init__(self, node):
        self.node = node
        self.commands = node.create_publisher(DriveCommand, COMMAND, TOPICS[COMMAND].qos)
        self.measurements = node.create_publisher(TiltMeasurement, MEASUREMENT,
                                                  TOPICS[MEASUREMENT].qos)
        self.status = node.create_publisher(ExperimentStatus, STATUS, TOPICS[STATUS].qos)
        self.reference = node.create_publisher(ReferenceChunk, REFERENCE, TOPICS[REFERENCE].qos)
        self.step = 0
        self.sent = 0

    def attack(self) -> None:
        for value, step_offset in ((math.nan, 0), (math.inf, 0), (1e9, 0), (-1e9, 1),
                                   (0.5, -1)):
            command = DriveCommand(run_token=12345, step=max(self.step + step_offset, 0),
                                   u_x_v=value, u_y_v=-value)
            self.commands.publish(command)
        self.measurements.publish(TiltMeasurement(run_token=12345, step=self.step + 1,
                                                  theta_x_rad=math.nan, theta_y_rad=0.0))
        self.reference.publish(ReferenceChunk(run_token=12345, start_step=self.step,
                                              step_period_s=1e-4, theta_x_rad=[1e-3] * 10,
                                              theta_y_rad=[math.nan] * 10))
        for state in (ExperimentStatus.STATE_READY, ExperimentStatus.STATE_FAILED):
            self.status.publish(ExperimentStatus(reporter='/controller', state=state,
                                                 run_token=12345, message='stranger'))
        self.status.publish(ExperimentStatus(reporter='/orchestrator',
                                             state=ExperimentStatus.STATE_RUNNING,
                                             run_token=999, nodes=['/plant'], total_steps=10,
                                             step_period_s=1e-4))
        self.sent += 1


FOREIGN_READER = Path(__file__).with_name('foreign_reader.py')
FOREIGN_READERS = {'slow_reader': 'slow', 'stalled_reader': 'never'}


def test_if_a_stranger_floods_every_topic_then_the_run_is_the_ros_free_loop_bit_for_bit(
        harness, tmp_path):
    """The flood and the lagging readers in one run (see the module docstring)."""
    # 12,000 steps: past the 10,001st publish a keep-all writer refuses (module docstring).
    experiment = experiment_copy(tmp_path, 'circle_mvstc', duration_s=1.2,
                                 report_window_s=[1.0, 1.2], seed=7,
                                 output_dir=str(tmp_path / 'runs'))
    for name, mode in FOREIGN_READERS.items():
        harness.run(name, [sys.executable, str(FOREIGN_READER), name, mode])

    def every_topic_read_by_both() -> bool:
        return all(set(FOREIGN_READERS) <= {
            info.node_name for info in harness.node.get_subscriptions_info_by_topic(topic)}
            for topic in TOPICS)
    harness.spin_until(every_topic_read_by_both, 60, 'the foreign readers on every topic')
    stranger = Stranger(harness.extra_node('controller'))

    def on_status(status):
        if status.reporter == '/plant':
            stranger.step = max(stranger.step, int(status.step))
    harness.node.create_subscription(ExperimentStatus, STATUS, on_status, TOPICS[STATUS].qos)
    process = subprocess.Popen([str(RUN), str(experiment), '--quiet', '--no-plots'],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                               start_new_session=True)
    try:
        # Ten attacks a second (each ten messages): every node rejects hundreds through the
        # run, past the events' rate limit, without the flood's own cost slowing the run more.
        while process.poll() is None:
            stranger.attack()
            harness.spin_for(0.1)
        output = process.stdout.read()
        assert process.returncode == 0, output
    finally:
        stranger.node.destroy_node()
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
            process.wait(timeout=30)
    assert stranger.sent > 20
    assert 'complete      the recording holds every message' in output, output
    assert 'LOST' not in output
    # Both readers were there all along, never ended by what they held back.
    assert all(spawned.process.poll() is None for spawned in harness.spawned)
    bag = next((tmp_path / 'runs').glob('circle_mvstc-*/circle_mvstc'))
    _check_offered_profiles(bag)
    # Bounded writer histories never wait for a reader; if a publish did wait (a reader of
    # the run's own, lagging), its event names who else reads the topic: only strangers
    # (the readers and this test's own node).
    strangers = {'/' + name for name in FOREIGN_READERS} | {'/test_harness'}
    for item in BagReader(bag).messages(['/pos/events']):
        if item.message.code == 'publish_delayed':
            text = item.message.text
            assert 'readers not of this run: ' in text, text
            named = text.split('readers not of this run: ')[1].split(' (')[0].split(', ')
            assert set(named) <= strangers, text
    nodes = decode_with_rosbags(bag)
    assert len(nodes['u']) == len(nodes['aimed']) == 12000
    data, law = simulate_experiment(load_experiment(experiment))
    assert law.active == 'mvstc' and not law.events
    np.testing.assert_array_equal(nodes['truth'], data.truth_rad)
    np.testing.assert_array_equal(nodes['measured'], data.measured_rad)
    np.testing.assert_array_equal(nodes['u'], data.u_v)
    # The controller aims at r((k+1) Ts): its recorded reference at step k is the shape's
    # value one step ahead, exactly.
    ahead = Ellipse(600e-6, 600e-6, 1.0, 0.0).sample(np.arange(1, 12001) * 1e-4)
    np.testing.assert_array_equal(nodes['aimed'], np.column_stack(ahead))
    assert set(read_signals(bag).command['source'][:, 0]) == {DriveCommand.SOURCE_MVSTC}
    assert '(2000 samples)' in output                    # steps 10000 .. 11999
    events = [(item.message.source, item.message.code, item.message.text)
              for item in BagReader(bag).messages(['/pos/events'])]
    rejected = [text for _, code, text in events if code == 'input_rejected']
    assert any('a command with run token 12345' in text for text in rejected)
    assert any(source == '/controller' and 'a measurement with run token 12345' in text
               for source, _, text in events)
    assert any(source == '/controller' and 'a reference chunk with run token 12345' in text
               for source, _, text in events)
    # Rate-limited: a handful in full per kind and node, then one per power of ten.
    assert len(rejected) < 40
    totals = [text for _, code, text in events if code == 'inputs_rejected']
    assert any(text.startswith('token: ') for text in totals)
    # The counts in the recorded sample blocks (up to each node's last block; the totals
    # events come at the very end): every kind the events named, at least the ones the
    # events reported in full, and no more than the totals.
    counts = read_signals(bag).rejected
    final = {source: dict(item.split(': ') for item in text.split(', '))
             for source, code, text in events if code == 'inputs_rejected'}
    for node, kinds in (('plant', ['token']), ('controller', ['reference_token', 'token'])):
        for kind in kinds:
            assert 5 <= counts[node][kind] <= int(final['/' + node][kind]), (counts, final)
    assert 'REJECTED      controller: reference_token ' in output


def _check_offered_profiles(bag) -> None:
    """The recording says what the nodes' writers offered: a bounded history."""
    from mcap.reader import make_reader
    from rclpy.qos import DurabilityPolicy
    from pos_recording.replay import qos_from_yaml
    with open(next(bag.glob('*.mcap')), 'rb') as stream:
        channels = make_reader(stream).get_summary().channels.values()
    offered = {c.topic: qos_from_yaml(c.metadata['offered_qos_profiles']) for c in channels}
    assert set(offered) == set(RECORDED_TOPICS)
    for topic, profile in offered.items():
        latched = TOPICS[topic].qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
        assert profile == {'history': 'keep_last', 'depth': TOPICS[topic].qos.depth,
                           'reliability': 'reliable',
                           'durability': 'transient_local' if latched else 'volatile'}, topic


def test_if_the_trusted_controller_sends_a_nan_command_then_the_plant_applies_the_last_valid():
    """The core's protection: NaN or inf in a command (with the right step and token, from
    the controller itself) is rejected; the step gets the last valid input (0 V before any)."""
    config = plant_config_from_file(ROOT / 'config/plant.yaml', 1e-4, seed=2,
                                    overrides={'hysteresis_model': 'bouc_wen'})
    clean, faulty = StagePlant(config), StagePlant(config)
    inputs = np.random.default_rng(4).uniform(-3, 3, (300, 2))
    for k, u in enumerate(inputs):
        clean.advance(inputs[k - 1] if k in (100, 200) else u)
        bad = {100: (math.nan, 1.0), 200: (math.inf, -math.inf)}.get(k)
        faulty.advance(bad if bad is not None else u)
        assert np.array_equal(clean.outputs().theta_rad, faulty.outputs().theta_rad), k
    assert faulty.rejected_inputs == 2 and clean.rejected_inputs == 0
    first = StagePlant(config)
    first.advance((math.nan, math.nan))
    reference = StagePlant(config)
    reference.advance((0.0, 0.0))
    assert np.array_equal(first.outputs().theta_rad, reference.outputs().theta_rad)


def test_if_a_node_reports_an_info_then_a_warning_event_then_both_are_published(harness):
    """rclpy refuses a second severity from one logging call site; a plant that logged the
    antenna's mount (INFO) died on its first rejected command (WARNING)."""
    from pos_common.events import EventReporter, Rejections
    from pos_common.publishing import PublisherSet
    events = EventReporter(harness.node, PublisherSet(harness.node))
    events.report(1, 'antenna_load_switch', 'mounted')
    rejections = Rejections(events)
    for step in range(2, 30):
        rejections.reject(step, 'non_finite', 'a NaN command')
    events.report(31, 'parameter_change', 'rho: 10.0 -> 5.0')
    assert rejections.counts == {'non_finite': 28}


def test_if_a_message_carries_the_run_token_then_it_is_never_foreign_even_past_the_counts():
    """The one account of FOREIGN messages (orchestrator and summarize alike): another run
    token is foreign; a message with the run's token is the run's, even one its node sent
    after the counts of its FINISHED status (a late event once showed as 'FOREIGN
    /pos/events: 1'); on /clock, which carries no token, what is beyond the nodes' counts
    is another's, once the run completed (before, the counts are not final)."""
    from types import SimpleNamespace
    from pos_analysis.signals import foreign_messages
    finished = {'/plant': SimpleNamespace(topics=['/clock', '/pos/events'],
                                          message_counts=[300, 4]),
                '/orchestrator': SimpleNamespace(topics=[], message_counts=[])}
    other = {'/pos/plant/samples': 2, '/pos/events': 0}
    assert foreign_messages(other, {'/clock': 302}, finished, complete=True) == {
        '/clock': 2, '/pos/plant/samples': 2}
    assert foreign_messages(other, {'/clock': 300}, finished, complete=True) == {
        '/pos/plant/samples': 2}
    assert foreign_messages(other, {'/clock': 302}, finished, complete=False) == {
        '/pos/plant/samples': 2}


def test_if_the_controller_sends_nan_and_strangers_publish_once_then_the_run_names_both(
        harness, tmp_path):
    """Through the nodes: the trusted controller sends one NaN command (step 1500) and
    records one NaN loop state (step 1600), fault injection; a stranger publishes one /clock
    (a topic without a run token) and one plant sample block with a foreign token. The run
    completes; the plant rejected the NaN and applied what its core applies (the last valid
    input: test above) — the recorded truth equals a plant core fed the recorded commands,
    bit for bit; the stranger's messages are named FOREIGN, not LOST, and not analysed."""
    import yaml
    from pos_common.param_spec import params_file_values
    from pos_common.topics import CLOCK, PLANT_SAMPLES
    from pos_plant_sim.parameters import PARAMETERS as PLANT_PARAMETERS
    from pos_plant_sim.plant import plant_config
    from pos_pointing_msgs.msg import PlantSamples
    from rosgraph_msgs.msg import Clock

    path = experiment_copy(tmp_path, 'circle_pid', duration_s=0.3, report_window_s=[0.1, 0.3],
                           output_dir=str(tmp_path / 'runs'))
    document = yaml.safe_load(path.read_text())
    document['experiment']['nodes']['controller']['parameters'] = {
        'fault_injection': {'nan_command_step': 1500, 'nan_diagnostic_step': 1600}}
    path.write_text(yaml.safe_dump(document))
    node = harness.node
    clock = node.create_publisher(Clock, CLOCK, TOPICS[CLOCK].qos)
    samples = node.create_publisher(PlantSamples, PLANT_SAMPLES, TOPICS[PLANT_SAMPLES].qos)
    steps = {'plant': 0}
    node.create_subscription(ExperimentStatus, STATUS, lambda m: steps.update(
        plant=max(steps['plant'], m.step)) if m.reporter == '/plant' else None,
        TOPICS[STATUS].qos)
    process = subprocess.Popen([str(RUN), str(path), '--no-plots'], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    try:
        harness.spin_until(lambda: steps['plant'] >= 500, 120, 'step 500')
        harness.spin_until(lambda: clock.get_subscription_count() >= 1
                           and samples.get_subscription_count() >= 1, 30, 'the recorder')
        clock.publish(Clock())
        samples.publish(PlantSamples(run_token=777, start_step=0, theta_x_rad=[1.0]))
        stdout, stderr = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
            process.wait(timeout=30)
    assert process.returncode == 0, stderr
    assert 'FOREIGN       /clock: 1 message(s)' in stdout
    assert 'FOREIGN       /pos/plant/samples: 1 message(s)' in stdout
    assert 'LOST' not in stdout and 'complete' in stdout
    (bag,) = (tmp_path / 'runs').glob('circle_pid-*/circle_pid')
    events = [(m.message.source, m.message.step, m.message.code, m.message.text)
              for m in BagReader(bag).messages(['/pos/events'])]
    assert ('/controller', 1500, 'fault_injected') in [e[:3] for e in events]
    assert ('/plant', 1500, 'input_rejected', 'the command for step 1500 has u = (nan, nan) '
            'V: the last valid input is applied instead') in events, events
    signals = read_signals(bag)
    u = signals.command['u']
    assert np.array_equal(signals.truth.steps, np.arange(3000))
    assert np.all(np.isnan(u[1500])) and np.all(np.isfinite(np.delete(u, 1500, axis=0)))
    diagnostics = signals.diagnostics
    at = int(np.flatnonzero(diagnostics.steps == 1600)[0])
    assert np.all(np.isnan(diagnostics['reference'][at]))
    # One account of what is foreign: the recording's own (summarize) is the orchestrator's.
    assert signals.foreign == {'/clock': 1, '/pos/plant/samples': 1}
    from pos_analysis.summary import format_summary, load_run, summarize
    again = format_summary(summarize(load_run(bag), (0.1, 0.3))).splitlines()
    assert [line for line in again if line.startswith('FOREIGN')] == \
        [line for line in stdout.splitlines() if line.startswith('FOREIGN')]
    config = load_experiment(path)
    plant_node = config.nodes['plant']
    plant = StagePlant(plant_config(params_file_values(
        list(plant_node.params_files), 'plant', PLANT_PARAMETERS, plant_node.parameters),
        config.sample_period_s, config.seed))
    for k in range(3000):
        assert np.array_equal(plant.outputs().theta_rad, signals.truth['theta'][k]), k
        plant.advance(u[k])
    assert plant.rejected_inputs == 1
