"""The live view's channels, builder, export options and layout (ROS-free, pos_live)."""

import json
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from harness import ROOT
from pos_analysis.signals import RecordingSignals
from pos_common.topic_names import CONTROLLER_SAMPLES, PLANT_SAMPLES, REFERENCE
from pos_live.channels import (CHANNELS, EVENTS_CHANNEL, LiveFrames, block_signals,
                               channel_fields, log_fields)
from pos_live.layout import layout_json, message_paths, split_path

TS = 1.0e-4


def _conforms(value, schema) -> bool:
    """Whether ``value`` has the JSON schema's type, recursively (what the channels use)."""
    kind = schema['type']
    if kind == 'object':
        properties = schema['properties']
        return (isinstance(value, dict) and set(schema['required']) <= set(value)
                and set(value) <= set(properties)
                and all(_conforms(value[k], properties[k]) for k in value))
    if kind == 'array':
        return isinstance(value, list) and all(_conforms(v, schema['items']) for v in value)
    return {'number': lambda v: isinstance(v, float) and not isinstance(v, bool),
            'integer': lambda v: isinstance(v, int) and not isinstance(v, bool),
            'boolean': lambda v: isinstance(v, bool),
            'string': lambda v: isinstance(v, str)}[kind](value)


def _plant_block(start: int, count: int, lateness=(), io_latency=None):
    """A PlantSamples block; a real-time one with ``lateness``, with the I/O latency
    ``io_latency`` (None: a tenth of the lateness; () none: recorded before it)."""
    steps = start + np.arange(count)
    return SimpleNamespace(
        start_step=start, step_period_s=TS, theta_x_rad=1e-6 * steps,
        theta_y_rad=-2e-6 * steps, omega_x_rad_s=np.zeros(count),
        omega_y_rad_s=np.zeros(count), u_applied_x_v=np.zeros(count),
        u_applied_y_v=np.zeros(count), stack_voltage_v=np.zeros(4 * count),
        hysteresis_state=[], hysteresis_size=0, hysteresis_layout='',
        antenna_loaded=[False] * count, disturbance_x_rad=np.zeros(count),
        disturbance_y_rad=np.zeros(count), measured_x_rad=1e-6 * steps + 1e-9,
        measured_y_rad=-2e-6 * steps - 1e-9, sensor_displacement_m=np.zeros(4 * count),
        rejected_kinds=[], rejected_counts=[], lateness_ns=list(lateness),
        missed=[value > 50_000 for value in lateness],
        io_latency_ns=[value // 10 for value in lateness] if io_latency is None
        else list(io_latency))


def _controller_block(start: int, count: int):
    steps = start + np.arange(count)
    return SimpleNamespace(
        start_step=start, step_period_s=TS, u_x_v=0.5 * steps, u_y_v=-0.25 * steps,
        saturated_x=[s % 4 == 0 for s in steps], saturated_y=[False] * count,
        source=bytes([1] * count), diagnostics_step=steps, health=bytes([2] * count),
        reference_x_rad=np.zeros(count), reference_y_rad=np.zeros(count),
        measured_x_rad=np.zeros(count), measured_y_rad=np.zeros(count), terms=[],
        term_count=0, term_layout='', parameters=(steps[:, None] * [1.0, -1.0]).ravel(),
        parameter_count=2, parameter_layout='a1,b0', covariance_diagonal=[],
        variance_count=0, covariance_trace=3.0 * steps,
        prediction_error_x_rad=1e-8 * steps, prediction_error_y_rad=np.zeros(count),
        rejected_kinds=[], rejected_counts=[])


def _reference_chunk(start: int, count: int):
    steps = start + np.arange(count)
    return SimpleNamespace(start_step=start, step_period_s=TS,
                           theta_x_rad=0.5e-6 * steps, theta_y_rad=np.full(count, 1e-6))


def _frames(builder, topic, message):
    return list(builder.frames(block_signals(topic, message), message.step_period_s))


def test_if_blocks_arrive_then_every_nth_step_is_published_with_its_step_and_run_time():
    builder = LiveFrames(every_steps=5)
    references = _frames(builder, REFERENCE, _reference_chunk(0, 20))
    assert [f.payload['step'] for f in references] == [0, 5, 10, 15]
    plant = _frames(builder, PLANT_SAMPLES, _plant_block(0, 12))
    tilt = [f for f in plant if f.topic == '/live/tilt']
    error = [f for f in plant if f.topic == '/live/error']
    assert [f.payload['step'] for f in tilt] == [0, 5, 10]
    # step 10 at Ts = 0.1 ms: 1 ms of run time, stamped in ns
    assert [f.log_time_ns for f in tilt] == [0, 500_000, 1_000_000]
    assert tilt[2].payload['true'] == {'x': 1e-6 * 10, 'y': -2e-6 * 10}
    assert tilt[2].payload['measured'] == {'x': 1e-6 * 10 + 1e-9, 'y': -2e-6 * 10 - 1e-9}
    # error = true - reference at the same step (by hand: 10e-6 - 5e-6, -20e-6 - 1e-6)
    assert error[2].payload['error']['x'] == pytest.approx(5e-6, abs=1e-18)
    assert error[2].payload['error']['y'] == pytest.approx(-21e-6, abs=1e-18)
    # step 15's reference waits for its truth; the next block uses it
    later = _frames(builder, PLANT_SAMPLES, _plant_block(12, 8))
    assert [f.payload['step'] for f in later if f.topic == '/live/error'] == [15]


def test_if_the_controller_block_is_read_then_drive_and_estimates_are_those_of_the_kept_steps():
    frames = _frames(LiveFrames(every_steps=4), CONTROLLER_SAMPLES, _controller_block(2, 10))
    drive = [f.payload for f in frames if f.topic == '/live/drive']
    mvstc = [f.payload for f in frames if f.topic == '/live/mvstc']
    assert [d['step'] for d in drive] == [4, 8]
    assert drive[0] == {'step': 4, 'drive': {'x': 2.0, 'y': -1.0}, 'saturated_x': True,
                        'saturated_y': False, 'source': 1}
    assert mvstc[1] == {'step': 8, 'health': 2, 'parameters': [8.0, -8.0],
                        'parameter_names': ['a1', 'b0'], 'covariance_trace': 24.0,
                        'prediction_error': {'x': 8e-8, 'y': 0.0}}


def test_if_a_real_time_block_carries_deadlines_then_they_are_published_and_lockstep_has_none():
    lateness = [1000 * k for k in range(6)]
    frames = _frames(LiveFrames(every_steps=3), PLANT_SAMPLES,
                     _plant_block(0, 6, lateness=lateness))
    assert [f.payload for f in frames if f.topic == '/live/deadline'] == [
        {'step': 0, 'lateness_ns': 0, 'missed': False, 'io_latency_ns': 0},
        {'step': 3, 'lateness_ns': 3000, 'missed': False, 'io_latency_ns': 300}]
    before = _frames(LiveFrames(every_steps=3), PLANT_SAMPLES,
                     _plant_block(0, 6, lateness=lateness, io_latency=()))
    assert [f.payload for f in before if f.topic == '/live/deadline'] == [
        {'step': 0, 'lateness_ns': 0, 'missed': False},
        {'step': 3, 'lateness_ns': 3000, 'missed': False}]
    assert all(_conforms(f.payload, CHANNELS['/live/deadline'].schema) for f in before
               if f.topic == '/live/deadline')
    lockstep = _frames(LiveFrames(every_steps=3), PLANT_SAMPLES, _plant_block(0, 6))
    assert not [f for f in lockstep if f.topic == '/live/deadline']


def test_if_frames_are_built_then_each_conforms_to_its_channels_schema():
    builder = LiveFrames(every_steps=1)
    frames = (_frames(builder, REFERENCE, _reference_chunk(0, 4))
              + _frames(builder, PLANT_SAMPLES, _plant_block(0, 4, lateness=[1, 2, 3, 4]))
              + _frames(builder, CONTROLLER_SAMPLES, _controller_block(0, 4)))
    assert {f.topic for f in frames} == set(CHANNELS)
    for frame in frames:
        assert _conforms(frame.payload, CHANNELS[frame.topic].schema), frame
        json.dumps(frame.payload, allow_nan=False)        # plain JSON, no NaN


def test_if_one_recording_is_read_whole_then_the_frames_equal_those_of_its_blocks():
    whole = RecordingSignals()
    for topic, message in ((REFERENCE, _reference_chunk(0, 30)),
                           (PLANT_SAMPLES, _plant_block(0, 15)),
                           (PLANT_SAMPLES, _plant_block(15, 15)),
                           (CONTROLLER_SAMPLES, _controller_block(0, 30))):
        from pos_analysis import signals as readers
        readers._READERS[topic](whole, message)
    for table in (whole.truth, whole.measurement, whole.command, whole.diagnostics,
                  whole.reference, whole.deadline):
        table.finish()
    at_once = LiveFrames(every_steps=7).frames(whole)
    builder = LiveFrames(every_steps=7)
    by_block = (_frames(builder, REFERENCE, _reference_chunk(0, 30))
                + _frames(builder, PLANT_SAMPLES, _plant_block(0, 15))
                + _frames(builder, PLANT_SAMPLES, _plant_block(15, 15))
                + _frames(builder, CONTROLLER_SAMPLES, _controller_block(0, 30)))
    assert sorted(at_once, key=repr) == sorted(by_block, key=repr)


def test_if_an_event_is_logged_then_its_severity_node_step_and_stamp_are_kept():
    event = SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(sec=1, nanosec=5)),
                            step=10000, source='/controller', severity=1,
                            code='estimator_fallback', text='covariance blew up')
    assert log_fields(event) == {
        'timestamp': (1, 5), 'level': 3, 'name': '/controller',
        'message': '[step 10000] estimator_fallback: covariance blew up'}
    assert [log_fields(SimpleNamespace(**dict(vars(event), severity=s)))['level']
            for s in (0, 2)] == [2, 4]


def test_if_every_steps_is_below_one_then_the_builder_refuses_it():
    with pytest.raises(ValueError, match='every_steps = 0: must be >= 1'):
        LiveFrames(0)


def test_if_the_layout_is_shipped_then_it_is_the_one_the_sdk_builds():
    shipped = (ROOT / 'config' / 'foxglove' / 'pointing.json').read_text(encoding='utf-8')
    assert shipped == layout_json(), 'run: python -m pos_live.layout config/foxglove/pointing.json'


def test_if_the_layout_names_a_message_path_then_the_channels_advertise_it():
    document = json.loads((ROOT / 'config' / 'foxglove' / 'pointing.json').read_text())
    paths = message_paths(document)
    topics = list(CHANNELS) + [EVENTS_CHANNEL]
    used = set()
    for path in paths:
        topic, field = split_path(path, topics)
        assert topic is not None, f'{path}: no channel of the live view'
        assert not field or field in channel_fields(topic), f'{path}: {topic} has no {field}'
        used.add(topic)
    # the panels the issue asks for: path, error, drive, estimates, events, deadlines
    assert used == set(topics), used
    assert {p['panelType'] for p in _panels(document)} >= {'Plot', 'Log', 'Parameters'}


def _panels(node):
    if isinstance(node, dict):
        if node.get('type') == 'panel':
            yield node
        for value in node.values():
            yield from _panels(value)
    elif isinstance(node, list):
        for item in node:
            yield from _panels(item)


def test_if_a_path_is_unknown_then_the_layout_check_reports_it():
    topics = list(CHANNELS)
    assert split_path('/live/tilt.true.z', topics) == ('/live/tilt', 'true.z')
    assert 'true.z' not in channel_fields('/live/tilt')
    assert split_path('/pos/plant/samples.theta_x_rad', topics)[0] is None
    assert split_path('/live/mvstc.parameters[0]', topics) == ('/live/mvstc', 'parameters')


@pytest.mark.parametrize('arguments, message', [
    (['{missing}', '--output', '{tmp}/out.mcap'], 'no such recording'),
    (['{missing}', '--output', '{tmp}/nodir/out.mcap'], 'no such directory'),
    (['{missing}', '--output', '{tmp}/exists.mcap'], 'exists'),
    (['{missing}', '--output', '{tmp}/out.mcap', '--every-steps', '0'], 'must be >= 1'),
])
def test_if_the_export_gets_bad_input_then_one_line_names_it_and_nothing_is_written(
        tmp_path, arguments, message):
    (tmp_path / 'exists.mcap').write_text('')
    argv = [a.format(missing=tmp_path / 'no_bag', tmp=tmp_path) for a in arguments]
    result = subprocess.run([sys.executable, '-m', 'pos_live.export', *argv],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('export_foxglove: ') and message in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ['exists.mcap']
