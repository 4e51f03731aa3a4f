"""The live bridge during a real lockstep run, seen by clients of the Foxglove WebSocket
protocol written against its published spec (foxglove/ws-protocol; the SDK 0.30 speaks
subprotocol ``foxglove.sdk.v1``), with ``websockets``: every channel's values equal the
bag's at those steps, a client joining mid-run gets the channels and the data from then on,
a client that never reads does not hold the run back, a parameter set from a client is a
``ros2 param set``; and the export of the same bag holds the same frames."""

import asyncio
import json
import os
import re
import socket
import subprocess
import time
from collections import defaultdict
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader

from foxglove_client import TOPICS, Client, decode_log
from harness import NodeHarness, executable, experiment_copy
from pos_analysis.signals import read_signals
from pos_live.channels import CHANNELS, EVENTS_CHANNEL
from pos_recording.bag import BagReader

RUN = executable('pos_experiment', 'run_experiment')
EXPORT = executable('pos_live', 'export_foxglove')
DURATION_S = 0.8
# Every step: 40,000 messages, more than the server's queue and the sockets hold for the
# client that never reads (about 15,000 here), so the server must drop some of its data.
LIVE_EVERY_STEPS = 1
LAST_STEP = 7999          # DURATION_S at Ts = 0.1 ms
SET_AT_STEP = 1500
# The second client joins once the first has read this step: early, because a reading
# client (Python) lags the bridge on a loaded machine.
JOIN_AFTER_STEP = 100

pytestmark = pytest.mark.nodes


async def _session(port: int, orchestrator: subprocess.Popen) -> dict:
    first, silent = Client('first'), Client('silent')
    await first.open(port)
    # The client that never reads past the channel list: a small socket buffer, so the
    # server's queue for it fills within the run.
    await silent.open(port, receive_buffer=4096)
    assert await first.read_until(lambda: first.last_step() >= JOIN_AFTER_STEP, 120), \
        'the first client saw no step of the run'
    second = Client('second')
    second.joined_after_step = first.last_step()
    await second.open(port)
    await first.read_until(lambda: first.last_step() >= SET_AT_STEP, 120)
    assert not first.closed and orchestrator.poll() is None, \
        f'the run ended before the client had read step {SET_AT_STEP} (it lagged the bridge)'
    await first.send({'op': 'setParameters', 'id': 'good', 'parameters': [
        {'name': '/controller.mvstc.rho', 'value': 5.5, 'type': 'float64'}]})
    await first.send({'op': 'setParameters', 'id': 'bad', 'parameters': [
        {'name': '/controller.mvstc.rho', 'value': -1.0, 'type': 'float64'}]})
    await first.send({'op': 'getParameters', 'id': 'after', 'parameterNames': [
        '/controller.mvstc.rho', '/controller.control_law']})
    await first.read_until(lambda: any(v.get('id') == 'after' for v in first.parameter_values),
                           60)
    while orchestrator.poll() is None:
        await first.read_until(lambda: False, 0.1)
        await second.read_until(lambda: False, 0.1)
    for client in (first, second):      # the last step's messages, then what follows it
        await client.read_until(lambda c=client: c.last_step() >= LAST_STEP, 30)
        await client.drain(0.3)
    await silent.drain(1.0)
    for client in (first, second, silent):
        await client.ws.close()
    return {'first': first, 'second': second, 'silent': silent}


@pytest.fixture(scope='module')
def live_run(tmp_path_factory):
    """One 0.8 s MVSTC circle run with the bridge as its ``nodes.live`` entry (started by the
    orchestrator with the run's token, on a free port, every step) and three clients."""
    tmp_path = tmp_path_factory.mktemp('live')
    harness = NodeHarness(tmp_path)
    try:
        experiment = experiment_copy(tmp_path, 'circle_mvstc', duration_s=DURATION_S,
                                     report_window_s=[0.1, DURATION_S],
                                     output_dir=str(tmp_path / 'runs'))
        document = yaml.safe_load(experiment.read_text())
        document['experiment']['nodes']['live'] = {
            'package': 'pos_live', 'executable': 'live_bridge', 'node_name': 'live_bridge',
            'parameters': {'port': 0, 'live_every_steps': LIVE_EVERY_STEPS}}
        experiment.write_text(yaml.safe_dump(document))
        orchestrator = harness.run('run_experiment',
                                   [str(RUN), str(experiment), '--quiet', '--no-plots'])
        deadline = time.monotonic() + 60
        port = None
        while port is None:
            for log in (tmp_path / 'runs').glob('*/logs/live.log'):
                match = re.search(r'serving Foxglove on ws://127\.0\.0\.1:(\d+)',
                                  log.read_text(errors='replace'))
                port = int(match.group(1)) if match else None
            assert orchestrator.process.poll() is None, orchestrator.log()
            assert time.monotonic() < deadline, 'the bridge did not start serving'
            time.sleep(0.1)
        clients = asyncio.run(_session(port, orchestrator.process))
        code = orchestrator.wait(timeout=120)
        assert code == 0, orchestrator.log()
        bag = next(Path(tmp_path / 'runs').glob('circle_mvstc-*/circle_mvstc'))
        bridge_log = next(Path(tmp_path / 'runs').glob('*/logs/live.log')).read_text()
        yield {'clients': clients, 'bag': bag, 'bridge_log': bridge_log,
               'signals': read_signals(bag), 'tmp_path': tmp_path}
    except BaseException:
        harness.print_logs()
        raise
    finally:
        harness.stop_all()
        harness.close()


def _send_buffer_limit() -> int:
    """Linux's largest TCP send buffer [bytes] (tcp_wmem's maximum; 0 if unknown)."""
    try:
        return int(Path('/proc/sys/net/ipv4/tcp_wmem').read_text().split()[2])
    except (OSError, IndexError, ValueError):
        return 0


def _bag_values(signals):
    """The live view's values by channel and step, from the bag (the recording's reader)."""
    reference = dict(zip(signals.reference.steps.tolist(),
                         signals.reference['reference'].tolist(), strict=True))
    truth = dict(zip(signals.truth.steps.tolist(), signals.truth['theta'].tolist(),
                     strict=True))
    measured = dict(zip(signals.measurement.steps.tolist(),
                        signals.measurement['measured'].tolist(), strict=True))
    drive = dict(zip(signals.command.steps.tolist(), signals.command['u'].tolist(),
                     strict=True))
    diagnostics = signals.diagnostics
    estimates = dict(zip(diagnostics.steps.tolist(), diagnostics['parameters'].tolist(),
                         strict=True))
    return reference, truth, measured, drive, estimates


def _check_values(client, signals):
    reference, truth, measured, drive, estimates = _bag_values(signals)
    period_ns = signals.sample_period_s * 1e9
    checked = 0
    for topic in CHANNELS:
        for log_time, message in client.messages[topic]:
            step = message['step']
            assert log_time == round(step * period_ns), (topic, step, log_time)
            if topic == '/live/reference':
                assert [message['reference']['x'], message['reference']['y']] == \
                    reference[step]
            elif topic == '/live/tilt':
                assert [message['true']['x'], message['true']['y']] == truth[step]
                assert [message['measured']['x'], message['measured']['y']] == measured[step]
            elif topic == '/live/error':
                # the suite's error: true tilt - reference, by hand from the bag's values
                assert message['error']['x'] == truth[step][0] - reference[step][0]
                assert message['error']['y'] == truth[step][1] - reference[step][1]
            elif topic == '/live/drive':
                assert [message['drive']['x'], message['drive']['y']] == drive[step]
            elif topic == '/live/mvstc':
                assert message['parameters'] == estimates[step]
                assert len(message['parameter_names']) == len(estimates[step])
            checked += 1
    return checked


def test_if_a_client_subscribes_during_a_run_then_every_channel_holds_the_bags_values(live_run):
    first = live_run['clients']['first']
    signals = live_run['signals']
    # started by the orchestrator at nice + 10 (nice adds to what the run inherited)
    assert f'; nice {min(19, os.nice(0) + 10)})' in live_run['bridge_log']
    assert {'parameters', 'time'} <= set(first.info['capabilities'])
    # Every channel but the real-time deadlines (a lockstep run has none) carried data.
    assert {t for t in TOPICS if first.messages[t]} == set(TOPICS) - {'/live/deadline'}
    assert _check_values(first, signals) > 5 * 1000
    steps = [m['step'] for _, m in first.messages['/live/tilt']]
    assert steps == sorted(steps) and len(set(steps)) == len(steps)
    # The clock follows the run: the server's time is a plant block's last step.
    assert first.times and first.times == sorted(first.times)
    assert max(first.times) <= round(signals.truth.steps[-1] * signals.sample_period_s * 1e9)


def test_if_the_run_has_events_then_the_client_gets_them_as_foxglove_logs(live_run):
    first = live_run['clients']['first']
    recorded = [item.message for item in BagReader(live_run['bag']).messages(['/pos/events'])]
    logs = [m for _, m in first.messages[EVENTS_CHANNEL]]
    expected = {(e.source, f'[step {e.step}] {e.code}: {e.text}', e.header.stamp.sec,
                 e.header.stamp.nanosec) for e in recorded}
    got = {(m['name'], m['message'], *m['timestamp']) for m in logs}
    assert got == expected and expected


def test_if_a_client_sets_a_parameter_then_the_controller_changes_as_by_ros2_param_set(live_run):
    first = live_run['clients']['first']
    recorded = [item.message for item in BagReader(live_run['bag']).messages(['/pos/events'])]
    changes = [e.text for e in recorded if e.code == 'parameter_change']
    assert changes == ['mvstc.rho: 10.0 -> 5.5']          # the good set; not the bad one
    # the bad one is in the record as a refused input, as after a ros2 param set
    refused = [e.text for e in recorded if e.code == 'input_rejected' and 'live set' in e.text]
    assert len(refused) == 1 and refused[0].startswith('a live set mvstc.rho := -1.0 was '
                                                       'refused: '), refused
    refusals = [s for s in first.statuses if '/controller.mvstc.rho' in s['message']]
    assert len(refusals) == 1 and refusals[0]['level'] == 2       # error
    # rclpy's own range check, as for ros2 param set
    assert "-1.0" in refusals[0]['message'] and 'refused' in refusals[0]['message']
    after = next(v for v in first.parameter_values if v.get('id') == 'after')
    values = {p['name']: p['value'] for p in after['parameters']}
    assert values == {'/controller.mvstc.rho': 5.5, '/controller.control_law': 'mvstc'}


def test_if_a_client_joins_mid_run_then_it_gets_the_channels_and_the_data_from_then_on(
        live_run):
    first, second = live_run['clients']['first'], live_run['clients']['second']
    assert {c['topic'] for c in second.channels.values()} == set(TOPICS)
    assert {c['schemaName'] for c in second.channels.values()} == \
        {spec.title for spec in CHANNELS.values()} | {'foxglove.Log'}
    # From then on: the first step it got is past what the first client had read when it
    # joined (the bridge was at least there), so nothing before its join was replayed.
    assert second.messages['/live/tilt'], 'the client that joined mid-run got no tilt'
    joined = second.messages['/live/tilt'][0][1]['step']
    assert joined > second.joined_after_step >= JOIN_AFTER_STEP
    assert second.last_step() == first.last_step()
    assert _check_values(second, live_run['signals']) > 0


def test_if_a_client_never_reads_then_the_run_completes_and_the_server_dropped_its_data(
        live_run):
    silent, first = live_run['clients']['silent'], live_run['clients']['first']
    signals = live_run['signals']
    assert signals.result is not None                   # the orchestrator's FINISHED
    assert len(signals.truth) == round(DURATION_S / signals.sample_period_s)
    # What reached the silent client is less than what the bridge sent a reading one: the
    # server dropped the rest of its queue (or closed it), not the run.
    published = int(re.search(r'published (\d+) messages', live_run['bridge_log']).group(1))
    print(f'bridge published {published}; reading client {first.data_count()}, silent '
          f'client {silent.data_count()} (closed by the server: {silent.closed})')
    assert silent.data_count() <= first.data_count() <= published
    # That it lost data depends on how much the sockets hold: about 15,000 of these messages
    # with Linux's default send-buffer limit (tcp_wmem's 4 MiB), where the check is made.
    if _send_buffer_limit() <= 4 << 20:
        assert silent.data_count() < first.data_count()


def test_if_the_bag_is_exported_then_the_mcap_holds_the_same_channels_and_values(live_run):
    output = live_run['tmp_path'] / 'live.mcap'
    result = subprocess.run([str(EXPORT), str(live_run['bag']), '--output', str(output)],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    exported = Client('export')
    with open(output, 'rb') as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        # the channels that hold messages (a lockstep run has no deadlines)
        assert {c.topic for c in summary.channels.values()} == set(TOPICS) - {'/live/deadline'}
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            decoded = (decode_log(message.data) if channel.topic == EVENTS_CHANNEL
                       else json.loads(message.data))
            exported.messages[channel.topic].append((message.log_time, decoded))
            assert schema.name == ('foxglove.Log' if channel.topic == EVENTS_CHANNEL
                                   else CHANNELS[channel.topic].title)
    signals = live_run['signals']
    # the live bridge's default decimation: the bag's steps that are multiples of 10
    steps = [m['step'] for _, m in exported.messages['/live/tilt']]
    assert steps == [k for k in signals.truth.steps.tolist() if k % 10 == 0]
    assert _check_values(exported, signals) >= 5 * len(steps)
    # the same messages the live client got at those steps (it got every step)
    live = live_run['clients']['first']
    for topic in CHANNELS:
        live_by_step = {m['step']: m for _, m in live.messages[topic]}
        shared = [m for _, m in exported.messages[topic] if m['step'] in live_by_step]
        assert all(live_by_step[m['step']] == m for m in shared)
        assert topic == '/live/deadline' or len(shared) > 100
    live_events = {m['message'] for _, m in live.messages[EVENTS_CHANNEL]}
    assert {m['message'] for _, m in exported.messages[EVENTS_CHANNEL]} == live_events


def _bridge_refusal(tmp_path, params):
    harness = NodeHarness(tmp_path)
    try:
        bridge = harness.start('pos_live', 'live_bridge', node_name='live_bridge',
                               params=params)
        code = bridge.wait(timeout=60)
        return code, [line for line in bridge.log().splitlines() if line.strip()]
    finally:
        harness.stop_all()
        harness.close()


def test_if_the_port_is_taken_then_the_bridge_says_so_in_one_line_and_exits_2(tmp_path):
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen()
        port = taken.getsockname()[1]
        code, lines = _bridge_refusal(tmp_path, {'port': port})
    assert code == 2 and len(lines) == 1, lines
    assert lines[0].startswith(f"live_bridge: parameters 'address' = '127.0.0.1', 'port' = "
                               f'{port}: cannot serve there'), lines


@pytest.mark.long
@pytest.mark.parametrize('params, message', [
    ({'port': 70000}, "parameter 'port' = 70000: allowed an integer in [0, 65535]"),
    ({'parameter_nodes': ['controller']},
     "parameter 'parameter_nodes' names 'controller': allowed fully qualified node names"),
    ({'live_every_steps': 0}, "parameter 'live_every_steps' = 0"),
])
def test_if_a_bridge_parameter_is_bad_then_one_line_names_it_and_the_exit_is_2(
        tmp_path, params, message):
    code, lines = _bridge_refusal(tmp_path, params)
    assert code == 2 and len(lines) == 1 and message in lines[0], lines


async def _watch_replay(port: int, last_steps: dict) -> Client:
    client = Client('replay')
    await client.open(port)
    # each channel's messages come in order, the channels interleaved as the bridge's
    # subscriptions are served: read until every channel has reached its last step
    await client.read_until(lambda: all(client.last_step(topic) >= step
                                        for topic, step in last_steps.items()), 120)
    await client.drain(0.3)
    await client.ws.close()
    return client


@pytest.mark.long
def test_if_a_recording_is_replayed_then_the_bridge_serves_what_the_export_holds(
        live_run, tmp_path):
    """The replay node fed to the bridge: the recorded run served the same way (paced by the
    bridge's reader), the same frames the export writes."""
    from pos_live.export import export_frames
    exported = defaultdict(list)
    for frame in export_frames(live_run['bag'], 10):
        exported[frame.topic].append(frame)
    last_steps = {topic: frames[-1].payload['step'] for topic, frames in exported.items()
                  if topic != EVENTS_CHANNEL}
    harness = NodeHarness(tmp_path)
    try:
        bridge = harness.start('pos_live', 'live_bridge', node_name='live_bridge',
                               params={'port': 0, 'live_every_steps': 10,
                                       'parameter_nodes': ['']})
        deadline = time.monotonic() + 60
        while not (match := re.search(r'serving Foxglove on ws://127\.0\.0\.1:(\d+)',
                                      bridge.log())):
            assert bridge.process.poll() is None and time.monotonic() < deadline, bridge.log()
            time.sleep(0.1)
        replay = harness.start('pos_recording', 'replay_node', node_name='replay', params={
            'bag_path': str(live_run['bag']), 'rate': 0.0, 'expand_samples': False,
            'subscribers': 1, 'topics': ['/pos/reference', '/pos/plant/samples',
                                         '/pos/controller/samples', '/pos/events']})
        client = asyncio.run(_watch_replay(int(match.group(1)), last_steps))
        assert replay.wait(timeout=120) == 0, replay.log()
    except BaseException:
        harness.print_logs()
        raise
    finally:
        harness.stop_all()
        harness.close()
    for topic in CHANNELS:
        served = [(t, m) for t, m in client.messages[topic]]
        assert served == [(f.log_time_ns, f.payload) for f in exported[topic]], topic


@pytest.mark.long
def test_if_rclpy_cannot_read_a_recording_then_its_own_schemas_give_the_same_frames(live_run):
    """The export's fallback (a recording of other message definitions): decoded with the
    recording's schemas by mcap-ros2, the frames equal those of rclpy's deserialization."""
    from pos_live.export import _decoded, _deserialized, _frames_from_messages, _run_token
    reader = BagReader(live_run['bag'])
    token = _run_token(reader)
    assert token
    compiled = _frames_from_messages(_deserialized(reader), token, 10)
    assert _frames_from_messages(_decoded(reader), token, 10) == compiled
