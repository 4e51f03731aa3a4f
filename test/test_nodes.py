"""The installed nodes, spawned by the harness: layout, parameter errors, the recorder."""

import array
import signal
from pathlib import Path

import pytest
import yaml
from ament_index_python.packages import get_packages_with_prefixes
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from harness import ROOT, executable
from pos_common.topics import MEASUREMENT, RECORDER_STATUS, TOPICS
from pos_recording.bag import BagReader
from pos_pointing_msgs.msg import ExperimentStatus, TiltMeasurement

NODES = [('pos_plant_sim', 'plant_node'), ('pos_controller', 'controller_node'),
         ('pos_trajectory', 'trajectory_node'), ('pos_recording', 'recorder_node'),
         ('pos_recording', 'replay_node'), ('pos_experiment', 'run_experiment'),
         ('pos_experiment', 'rerun'), ('pos_experiment', 'report'),
         ('pos_analysis', 'summarize')]
PACKAGES = ('pos_pointing_msgs', 'pos_stage_model', 'pos_common', 'pos_plant_sim',
            'pos_controller', 'pos_trajectory', 'pos_recording', 'pos_analysis',
            'pos_simulation', 'pos_experiment')


def test_every_package_is_in_the_ament_index_and_every_executable_in_lib_pkg():
    packages = get_packages_with_prefixes()
    for package in PACKAGES:
        assert package in packages
    for package, name in NODES:
        path = executable(package, name)
        assert path.is_file() and path.parent == Path(packages[package]) / 'lib' / package


@pytest.mark.parametrize('package, name, params, expected', [
    ('pos_plant_sim', 'plant_node', {'u_limit_v': -1.0},
     "parameter 'u_limit_v' = -1.0: allowed a double in [0.1, 10]"),
    ('pos_plant_sim', 'plant_node', {'u_limit_v': 'five'},
     "parameter 'u_limit_v' = 'five' (str): expected a double in [0.1, 10]"),
    ('pos_plant_sim', 'plant_node', {'hysteresis_model': 'preisach'},
     "parameter 'hysteresis_model' = 'preisach': allowed one of 'none'"),
    ('pos_plant_sim', 'plant_node', {'sample_rate_hz': 1.0},
     "unknown parameter 'sample_rate_hz' for node 'plant'"),
    ('pos_controller', 'controller_node', {'pid_x': {'ki_v_per_rad_s': 'abc'}},
     "parameter 'pid_x.ki_v_per_rad_s' = 'abc' (str)"),
    ('pos_trajectory', 'trajectory_node', {'amplitude_urad': 2000.0},
     'amplitude_urad = 2000, frequency_hz = 1): trajectory peak on x = 2000.0 urad: beyond '
     'the stage range'),
    ('pos_recording', 'recorder_node', {'compression': 'gzip'},
     "parameter 'compression' = 'gzip': allowed one of 'none', 'zstd'"),
])
def test_if_a_parameter_is_bad_then_the_node_exits_nonzero_with_one_line(
        harness, tmp_path, package, name, params, expected):
    node_name = {'plant_node': 'plant', 'controller_node': 'controller',
                 'trajectory_node': 'trajectory', 'recorder_node': 'recorder'}[name]
    spawned = harness.start(package, name, params=params, node_name=node_name)
    code = spawned.wait(timeout=60)
    lines = [line for line in spawned.log().splitlines() if line.strip()]
    assert code == 2
    assert len(lines) == 1, lines
    assert expected in lines[0]


@pytest.mark.parametrize('override, expected', [
    ('u_limt_v:=1.0', "unknown parameter 'u_limt_v' for node 'plant'"),
    ('u_limit_v:=1', "parameter 'u_limit_v' = 1 (int): expected a double in [0.1, 10]"),
    ('u_limit_v:=20.0', "parameter 'u_limit_v' = 20.0: allowed a double in [0.1, 10]"),
])
def test_if_a_command_line_override_is_bad_then_the_node_exits_2_with_one_line(
        harness, override, expected):
    spawned = harness.start('pos_plant_sim', 'plant_node',
                            args=['--ros-args', '-p', override])
    code = spawned.wait(timeout=60)
    lines = [line for line in spawned.log().splitlines() if line.strip()]
    assert code == 2 and len(lines) == 1 and expected in lines[0], lines


@pytest.mark.parametrize('content, expected', [
    (None, "params file '{path}': cannot read (No such file or directory)"),
    ('plant: [\n', "params file '{path}': not valid YAML (while parsing"),
    ('- 1.0\n', "params file '{path}': expected a mapping of node names"),
])
def test_if_a_params_file_is_missing_or_not_yaml_then_the_node_exits_2_with_one_line(
        harness, tmp_path, content, expected):
    path = tmp_path / 'plant.yaml'
    if content is not None:
        path.write_text(content)
    spawned = harness.start('pos_plant_sim', 'plant_node',
                            args=['--ros-args', '--params-file', str(path)])
    code = spawned.wait(timeout=60)
    lines = [line for line in spawned.log().splitlines() if line.strip()]
    assert code == 2 and len(lines) == 1, lines
    assert expected.format(path=path) in lines[0]


def test_if_a_shared_section_names_an_unknown_parameter_then_the_node_exits_2(harness):
    spawned = harness.start('pos_plant_sim', 'plant_node', params={'u_limt_v': 1.0})
    code = spawned.wait(timeout=60)
    lines = [line for line in spawned.log().splitlines() if line.strip()]
    assert code == 2 and len(lines) == 1 and "unknown parameter 'u_limt_v'" in lines[0], lines


def _parameters_of(harness, node_name: str) -> dict:
    """Every parameter of a running node through its ListParameters and GetParameters
    services, as ``ros2 param dump`` reads them."""
    from rcl_interfaces.srv import GetParameters, ListParameters
    from rclpy.parameter import parameter_value_to_python
    listing = harness.node.create_client(ListParameters, f'/{node_name}/list_parameters')
    getter = harness.node.create_client(GetParameters, f'/{node_name}/get_parameters')
    harness.spin_until(lambda: listing.service_is_ready() and getter.service_is_ready(), 30,
                       f'the parameter services of {node_name}')
    names = sorted(harness.call(listing, ListParameters.Request(), 'ListParameters')
                   .result.names)
    answer = harness.call(getter, GetParameters.Request(names=names), 'GetParameters')
    values = [parameter_value_to_python(value) for value in answer.values]
    harness.node.destroy_client(listing)
    harness.node.destroy_client(getter)
    return {name: list(value) if isinstance(value, (tuple, array.array)) else value
            for name, value in zip(names, values, strict=True)}


def _descriptions_of(harness, node_name: str, names) -> dict:
    """{name: ParameterDescriptor} of a running node through its DescribeParameters service,
    as ``ros2 param describe`` reads them."""
    from rcl_interfaces.srv import DescribeParameters
    client = harness.node.create_client(DescribeParameters,
                                        f'/{node_name}/describe_parameters')
    harness.spin_until(client.service_is_ready, 30, f'the describe service of {node_name}')
    answer = harness.call(client, DescribeParameters.Request(names=list(names)),
                          'DescribeParameters')
    harness.node.destroy_client(client)
    return {d.name: d for d in answer.descriptors}


def _one_message_bag(path: Path) -> Path:
    """A bag of one measurement, written by the suite's writer (enough for a replay to
    start)."""
    from rclpy.serialization import serialize_message
    from pos_recording.bag import qos_to_yaml
    from pos_recording.bag_writer import BagWriter
    with BagWriter(path) as bag:
        connection = bag.add_connection(MEASUREMENT, 'pos_pointing_msgs/msg/TiltMeasurement',
                                        qos_to_yaml('keep_all', 0, 'reliable', 'volatile'))
        bag.write(connection, 1000, serialize_message(TiltMeasurement(step=0)), 1000)
    return path


@pytest.mark.parametrize('package, name, node_name, table', [
    ('pos_trajectory', 'trajectory_node', 'trajectory', 'pos_trajectory.parameters'),
    ('pos_recording', 'replay_node', 'replay', 'pos_recording.replay_parameters'),
])
def test_if_a_node_is_listed_and_described_then_it_shows_its_parameters_table(
        harness, tmp_path, package, name, node_name, table):
    import importlib
    from pos_common.param_spec import SpecTable
    from pos_common.params import descriptor
    specs = importlib.import_module(table).PARAMETERS
    assert isinstance(specs, SpecTable)
    given = ({'bag_path': str(_one_message_bag(tmp_path / 'bag')), 'paused': True}
             if name == 'replay_node' else {})
    harness.start(package, name, params=given or None, node_name=node_name)
    listed = _parameters_of(harness, node_name)
    assert set(listed) == set(specs.by_name) | {'use_sim_time',
                                                'start_type_description_service'}
    assert {key: listed[key] for key in specs.by_name} == {**specs.defaults(), **given}
    described = _descriptions_of(harness, node_name, specs.by_name)
    for spec in specs:
        expected = descriptor(spec)
        got = described[spec.name]
        assert (got.description, got.read_only) == (expected.description, expected.read_only)
        assert [(r.from_value, r.to_value) for r in got.floating_point_range] == \
            [(r.from_value, r.to_value) for r in expected.floating_point_range], spec.name
        assert [(r.from_value, r.to_value) for r in got.integer_range] == \
            [(r.from_value, r.to_value) for r in expected.integer_range], spec.name


def _dump_document(node_name: str, parameters: dict) -> dict:
    """ros2 param dump's YAML: ``{/node: {ros__parameters: {...}}}``, names nested by dots."""
    tree: dict = {}
    for name, value in parameters.items():
        *groups, leaf = name.split('.')
        branch = tree
        for group in groups:
            branch = branch.setdefault(group, {})
        branch[leaf] = value
    return {f'/{node_name}': {'ros__parameters': tree}}


@pytest.mark.parametrize('package, name, node_name, config', [
    ('pos_controller', 'controller_node', 'controller', 'controller_mvstc.yaml'),
])
def test_if_a_node_is_dumped_then_the_dump_loads_back_with_the_same_values(
        harness, tmp_path, package, name, node_name, config):
    first = harness.start(package, name, params_file=ROOT / 'config' / config)
    dumped = _parameters_of(harness, node_name)
    assert {'use_sim_time', 'start_type_description_service'} <= set(dumped)
    harness.stop(first)
    dump = tmp_path / 'dump.yaml'
    dump.write_text(yaml.safe_dump(_dump_document(node_name, dumped)))
    harness.start(package, name, params_file=dump)
    assert _parameters_of(harness, node_name) == dumped


def _measurement_feed(harness):
    """A measurement publisher matched to the recorder, and the recorder's counts by topic."""
    harness.wait_for_subscribers(MEASUREMENT)
    publisher = harness.node.create_publisher(TiltMeasurement, MEASUREMENT,
                                              TOPICS[MEASUREMENT].qos)
    counts = {}
    harness.node.create_subscription(
        ExperimentStatus, RECORDER_STATUS,
        lambda m: counts.update(zip(m.topics, m.message_counts, strict=True)),
        TOPICS[RECORDER_STATUS].qos)
    harness.spin_until(lambda: publisher.get_subscription_count() >= 1, 30, 'matching')
    return publisher, counts


@pytest.mark.parametrize('stop_signal', [signal.SIGINT, signal.SIGTERM], ids=['sigint', 'sigterm'])
def test_if_the_recorder_is_interrupted_mid_run_then_its_bag_is_valid_with_true_counts(
        harness, tmp_path, stop_signal):
    bag_dir = tmp_path / 'interrupted'
    recorder = harness.start('pos_recording', 'recorder_node',
                             params={'bag_path': str(bag_dir), 'status_period_s': 0.05,
                                     'topics': [MEASUREMENT]},
                             node_name='recorder')
    publisher, counts = _measurement_feed(harness)
    for k in range(300):
        publisher.publish(TiltMeasurement(step=k, theta_x_rad=float(k) * 1e-6))
    harness.spin_until(lambda: counts.get(MEASUREMENT, 0) >= 300, 30, '300 recorded')
    for k in range(300, 400):
        publisher.publish(TiltMeasurement(step=k))
    recorder.process.send_signal(stop_signal)
    assert recorder.wait(timeout=30) == 0

    file_counts = BagReader(bag_dir).topic_counts()
    assert 300 <= file_counts[MEASUREMENT] <= 400
    with AnyReader([bag_dir], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        steps = [reader.deserialize(raw, c.msgtype).step
                 for c, _, raw in reader.messages() if c.topic == MEASUREMENT]
        assert steps == list(range(file_counts[MEASUREMENT]))
        assert {c.topic: c.msgcount for c in reader.connections}[MEASUREMENT] == len(steps)
    # The rosbag2 metadata record lists the true count too.
    stored = yaml.safe_load(BagReader(bag_dir).metadata()['rosbag2']['serialized_metadata'])
    per_topic = {t['topic_metadata']['name']: t['message_count']
                 for t in stored['rosbag2_bagfile_information']['topics_with_message_count']}
    assert per_topic[MEASUREMENT] == len(steps)


def test_if_topics_are_selected_by_list_regex_and_exclusion_then_those_are_recorded():
    from pos_recording.errors import RecordingConfigError
    from pos_recording.recorder_node import select_topics
    assert select_topics(['/pos/truth'], r'^/pos/(command|measurement)$') == [
        '/pos/measurement', '/pos/command', '/pos/truth']
    everything = select_topics([''], r'.', r'diagnostics|^/clock$')
    assert '/pos/controller/diagnostics' not in everything and '/clock' not in everything
    assert '/pos/status' in everything and '/pos/recorder/status' not in everything
    with pytest.raises(RecordingConfigError, match="'topics_regex' = '\\(': not a regular"):
        select_topics([''], '(')
    with pytest.raises(RecordingConfigError, match='select no topic'):
        select_topics(['/pos/truth'], '', 'truth')


def test_if_the_recorder_compresses_with_zstd_then_both_readers_read_the_bag(harness, tmp_path):
    bag_dir = tmp_path / 'zstd'
    recorder = harness.start('pos_recording', 'recorder_node', node_name='recorder',
                             params={'bag_path': str(bag_dir), 'compression': 'zstd',
                                     'topics': [MEASUREMENT], 'status_period_s': 0.05})
    publisher, counts = _measurement_feed(harness)
    for k in range(200):
        publisher.publish(TiltMeasurement(step=k))
    harness.spin_until(lambda: counts.get(MEASUREMENT, 0) >= 200, 30, '200 recorded')
    harness.stop(recorder)
    from mcap.reader import make_reader
    with open(next(bag_dir.glob('*.mcap')), 'rb') as stream:
        chunks = list(make_reader(stream).get_summary().chunk_indexes)
    assert chunks and all(c.compression == 'zstd' for c in chunks)
    assert [m.message.step for m in BagReader(bag_dir).messages()] == list(range(200))
    with AnyReader([bag_dir], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        assert {c.topic: c.msgcount for c in reader.connections} == {MEASUREMENT: 200}


def test_if_a_node_starts_in_enforced_secure_mode_then_the_pinned_middleware_refuses(
        harness, tmp_path, monkeypatch):
    """The evidence for docs/safety.md, 'Secure mode': a keystore for the node's enclave and
    ROS_SECURITY_ENABLE/Enforce make rcl ask Fast DDS for its security plugins, which the
    pinned wheels lack (built without -DSECURITY=ON). The node says so in one line and
    exits 2 — it never runs unsecured while Enforce was asked for. When the wheels gain DDS
    Security this test fails, and secure mode can be built."""
    enclave = tmp_path / 'keystore' / 'enclaves' / 'plant'
    enclave.mkdir(parents=True)
    for name in ('identity_ca.cert.pem', 'cert.pem', 'key.pem', 'permissions_ca.cert.pem',
                 'governance.p7s', 'permissions.p7s'):
        (enclave / name).write_text('not a real key\n')
    monkeypatch.setenv('ROS_SECURITY_KEYSTORE', str(tmp_path / 'keystore'))
    monkeypatch.setenv('ROS_SECURITY_ENABLE', 'true')
    monkeypatch.setenv('ROS_SECURITY_STRATEGY', 'Enforce')
    spawned = harness.start('pos_plant_sim', 'plant_node',
                            args=['--ros-args', '--enclave', '/plant'])
    assert spawned.wait(timeout=60) == 2
    last = [line for line in spawned.log().splitlines() if line.strip()][-1]
    assert last.startswith('plant_node: cannot create the node: error creating node: This '
                           "Fast DDS version doesn't have the security libraries"), last


def test_if_an_experiment_asks_for_security_then_it_is_refused_in_one_line(tmp_path):
    from pos_common.errors import ConfigError
    from pos_simulation.experiment import load_experiment
    document = yaml.safe_load((ROOT / 'config/experiments/circle_pid.yaml').read_text())
    document['experiment']['security'] = True
    path = tmp_path / 'secure.yaml'
    path.write_text(yaml.safe_dump(document))
    with pytest.raises(ConfigError, match=r"security = True: DDS Security \(SROS2\) needs "
                                          'Fast DDS built with -DSECURITY=ON'):
        load_experiment(path)
