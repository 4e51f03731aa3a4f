"""Configuration files: installed with the packages, found from any directory, and no file
whatsoever gets past the loaders as anything but one line.

The loaders are fuzzed with hypothesis (seeded under make test, exploring under make soak:
harness.fuzzed): random YAML structures, wrong types, NaN, inf, huge numbers, unknown keys,
non-UTF-8 bytes, empty files and directories.
"""

import math
import subprocess
from pathlib import Path

import pytest
import yaml
from ament_index_python.packages import get_package_share_directory
from hypothesis import given
from hypothesis import strategies as st

from harness import ROOT, executable, experiment_copy, fuzzed
from pos_common.errors import ConfigError
from pos_common.node_main import params_file_problem
from pos_common.param_spec import params_file_values
from pos_simulation.errors import ExperimentConfigError
from pos_simulation.experiment import load_experiment
from pos_plant_sim.parameters import PARAMETERS as PLANT_PARAMETERS

CONFIG = ROOT / 'config'
PACKAGE_OF = {'plant': 'pos_plant_sim', 'controller': 'pos_controller',
              'trajectory': 'pos_trajectory', 'recorder': 'pos_recording'}


def _installed(package: str, inside: str) -> Path:
    return Path(get_package_share_directory(package)) / inside


def test_if_the_workspace_is_built_then_every_config_file_is_installed_unchanged():
    shipped = sorted(CONFIG.glob('*.yaml')) + sorted(CONFIG.glob('experiments/*.yaml'))
    assert len(shipped) > 20
    for path in shipped:
        if path.parent.name == 'experiments':
            package = 'pos_experiment'
        else:
            package = PACKAGE_OF[path.name.split('_')[0].split('.')[0]]
        installed = _installed(package, str(path.relative_to(ROOT)))
        assert installed.read_text() == path.read_text(), path


@pytest.mark.parametrize('form', ['mapping', 'url', 'relative'])
def test_if_an_experiment_names_params_files_by_package_then_the_installed_ones_are_used(
        tmp_path, monkeypatch, form):
    monkeypatch.chdir(tmp_path)
    document = yaml.safe_load((CONFIG / 'experiments/circle_pid.yaml').read_text())
    for role, node in document['experiment']['nodes'].items():
        file = node['params_file']
        node['params_file'] = {'mapping': {'package': PACKAGE_OF[role], 'file': file},
                               'url': f'package://{PACKAGE_OF[role]}/{file}',
                               'relative': file}[form]
    path = tmp_path / 'elsewhere' / 'circle.yaml'   # no config/ beside it: no project root
    path.parent.mkdir()
    path.write_text(yaml.safe_dump(document))
    config = load_experiment(path)
    for role, node in config.nodes.items():
        expected = _installed(PACKAGE_OF[role], document['experiment']['nodes'][role][
            'params_file']['file'] if form == 'mapping' else
            document['experiment']['nodes'][role]['params_file'].removeprefix(
                f'package://{PACKAGE_OF[role]}/'))
        assert node.params_files == (expected,)


def test_if_an_installed_experiment_is_named_then_it_loads_from_any_directory(tmp_path,
                                                                              monkeypatch):
    monkeypatch.chdir(tmp_path)
    config = load_experiment('circle_pid')
    assert config.source_path == _installed('pos_experiment',
                                            'config/experiments/circle_pid.yaml')
    assert config.output_dir == tmp_path / 'runs'     # never into the install tree
    assert config.nodes['plant'].params_files == (_installed('pos_plant_sim',
                                                             'config/plant.yaml'),)
    assert load_experiment('package://pos_experiment/config/experiments/step_x_pid.yaml'
                           ).name == 'step_x_pid'


@pytest.mark.parametrize('entry, expected', [
    ({'package': 'pos_no_such_package', 'file': 'config/plant.yaml'},
     "package 'pos_no_such_package' is not installed"),
    ('package://pos_plant_sim', 'expected package://<package>/<path'),
    ({'package': 'pos_plant_sim'}, 'expected {package: <package>, file:'),
    ('package://pos_plant_sim/config/nothing.yaml', 'nothing.yaml'),
    (3, 'expected a path, package://'),
])
def test_if_a_params_file_entry_is_bad_then_one_line_names_it(tmp_path, entry, expected):
    document = yaml.safe_load((CONFIG / 'experiments/circle_pid.yaml').read_text())
    document['experiment']['nodes']['plant']['params_file'] = entry
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump(document))
    with pytest.raises(ConfigError) as raised:
        load_experiment(path)
    message = str(raised.value)
    assert expected in message and 'nodes.plant.params_file' in message
    assert '\n' not in message


@pytest.mark.parametrize('key, value, expected', [
    ('namespace', '1stage', "namespace = '1stage': '1stage' is not a ROS namespace"),
    ('namespace', 'a//b', "namespace = 'a//b': 'a//b' is not a ROS namespace"),
    ('namespace', 7, 'namespace = 7: 7 is not a string'),
    ('publish_clock', 'yes', "publish_clock = 'yes': expected true or false"),
])
def test_if_a_namespace_or_publish_clock_is_bad_then_one_line_names_it(tmp_path, key, value,
                                                                          expected):
    path = experiment_copy(tmp_path, 'circle_pid', **{key: value})
    with pytest.raises(ExperimentConfigError) as caught:
        load_experiment(path)
    assert expected in str(caught.value) and '\n' not in str(caught.value)


@pytest.mark.parametrize('nice, expected', [
    (20, 'nodes.live.nice = 20: expected an integer from 0 to 19'),
    (-1, 'nodes.live.nice = -1: expected an integer from 0 to 19'),
    (True, 'nodes.live.nice = True: expected an integer'),
    ('5', "nodes.live.nice = '5': expected an integer"),
])
def test_if_a_nodes_nice_is_bad_then_one_line_names_it(tmp_path, nice, expected):
    document = yaml.safe_load((CONFIG / 'experiments/circle_pid.yaml').read_text())
    document['experiment']['nodes']['live'] = {'package': 'pos_live',
                                               'executable': 'live_bridge', 'nice': nice}
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump(document))
    with pytest.raises(ExperimentConfigError) as caught:
        load_experiment(path)
    assert expected in str(caught.value) and '\n' not in str(caught.value)


def test_if_the_live_bridge_runs_then_it_is_niced_unless_its_entry_says_otherwise(tmp_path):
    """The watcher yields the cores to the loop: nice 10 by default (with ``--live`` or a
    ``nodes.live`` entry), what the entry gives otherwise; the other nodes 0."""
    from pos_simulation.experiment import with_live
    config = with_live(load_experiment(experiment_copy(tmp_path, 'circle_pid')))
    assert config.nodes['live'].nice == 10
    assert {spec.nice for role, spec in config.nodes.items() if role != 'live'} == {0}
    document = yaml.safe_load((CONFIG / 'experiments/circle_pid.yaml').read_text())
    document['experiment']['nodes']['live'] = {'package': 'pos_live',
                                               'executable': 'live_bridge', 'nice': 0}
    path = tmp_path / 'plain.yaml'
    path.write_text(yaml.safe_dump(document))
    assert load_experiment(path).nodes['live'].nice == 0


def test_if_a_namespace_is_given_then_nodes_are_under_it_and_the_clock_is_off_by_default(
        tmp_path):
    config = load_experiment(experiment_copy(tmp_path, 'circle_pid', namespace='stage_a/'))
    assert config.namespace == '/stage_a' and not config.publish_clock
    assert config.nodes['plant'].fully_qualified_name == '/stage_a/plant'
    plain = load_experiment(experiment_copy(tmp_path, 'circle_pid'))
    assert plain.namespace == '' and plain.publish_clock
    assert plain.nodes['plant'].fully_qualified_name == '/plant'


HUGE = 10**401       # an integer YAML reads exactly, beyond every float (1.8e308)


def _short_id(value):
    return 'huge' if isinstance(value, int) and abs(value) > 1e300 else None


@pytest.mark.parametrize('key, value, expected', [
    ('duration_s', HUGE, 'duration_s = 1000000000'),
    ('duration_s', True, 'duration_s = True: expected a number in (0, 86400]'),
    ('sample_period_s', HUGE, 'sample_period_s = 1000000000'),
    ('sample_period_s', 5e-324, 'duration_s / sample_period_s'),   # inf steps
    ('duration_s', 1e-9, 'duration_s / sample_period_s'),          # no step at all
    ('stall_timeout_s', HUGE, 'stall_timeout_s = 1000000000'),
    ('startup_timeout_s', -HUGE, 'startup_timeout_s = -1000000000'),
    ('report_window_s', [0, HUGE], 'report_window_s = [0, 1000000000'),
    ('report_window_s', [False, 1.0], 'report_window_s = [False, 1.0]'),
    ('seed', HUGE, 'seed = 1000000000'),
    ('metrics', {'step_response': {'tolerance': HUGE}},
     'metrics.step_response.tolerance = 1000000000'),
    ('metrics', {'frequency_response': {'band_hz': [10.0, HUGE]}},
     'metrics.frequency_response.band_hz = [10.0, 1000000000'),
    ('metrics', {'frequency_response': {'band_hz': [10.0, math.nan]}},
     'metrics.frequency_response.band_hz = [10.0, nan]'),
    ('metrics', {'staircase': {'min_step_urad': True}},
     'metrics.staircase.min_step_urad = True'),
], ids=_short_id)
def test_if_a_number_of_the_experiment_is_huge_or_no_number_then_one_line_names_it(
        tmp_path, key, value, expected):
    """Integers beyond a float's range (YAML reads 401 digits exactly), booleans, NaN, and
    a length that gives no step or more than 2^63: one line naming the key and the value,
    never an OverflowError."""
    path = experiment_copy(tmp_path, 'circle_pid', **{key: value})
    with pytest.raises(ConfigError) as raised:
        load_experiment(path)
    message = str(raised.value)
    assert expected in message and '\n' not in message, message
    assert len(message) < 300, message        # a 401-digit value is shortened


def test_if_a_yaml_integer_has_more_digits_than_python_converts_then_one_line_names_it(
        tmp_path):
    """Python refuses to read an integer of more than 4300 digits (int_max_str_digits):
    yaml.safe_load raises ValueError, which must not escape as a traceback."""
    path = experiment_copy(tmp_path, 'circle_pid')
    path.write_text(path.read_text().replace('seed: 1', 'seed: ' + '9' * 5000))
    with pytest.raises(ConfigError) as raised:
        load_experiment(path)
    assert str(path) in str(raised.value) and '\n' not in str(raised.value)
    assert len(str(raised.value)) < 400


@pytest.mark.parametrize('where', ['experiment', 'plant', 'metrics', 'params file'])
def test_if_an_unknown_key_holds_a_line_break_then_the_error_is_still_one_line(tmp_path, where):
    """Found by the explore profile (make soak): a YAML key of a line break, {"\\n": null},
    named in the error split it over two lines. Any line break Python's splitlines knows."""
    for key in ('\n', 'a\rb', 'x\u2028y', '\x85'):
        if where == 'params file':
            path = tmp_path / 'broken.params.yaml'
            path.write_text(yaml.safe_dump({'/**': {'ros__parameters': {key: None}}}))
            with pytest.raises(ConfigError) as raised:
                params_file_values(path, 'plant', PLANT_PARAMETERS)
        else:
            document = yaml.safe_load((CONFIG / 'experiments/circle_pid.yaml').read_text())
            section = document['experiment']
            target = {'experiment': section, 'plant': section['nodes']['plant']}.get(where)
            if target is None:
                section['metrics'] = target = {}
            target[key] = None
            path = tmp_path / 'broken.yaml'
            path.write_text(yaml.safe_dump(document))
            with pytest.raises(ConfigError) as raised:
                load_experiment(path)
        assert len(str(raised.value).splitlines()) == 1, repr(str(raised.value))
        assert repr(key)[1:-1] in str(raised.value)


# -- fuzzing ----------------------------------------------------------------------------------
SCALARS = st.one_of(
    st.none(), st.booleans(), st.integers(-2**70, 2**70), st.text(max_size=12),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 10**400, '', 'none',
                     'package://', '/', '.']))
KEYS = st.one_of(st.text(max_size=12), st.sampled_from(
    ['experiment', 'name', 'duration_s', 'sample_period_s', 'seed', 'nodes', 'plant',
     'controller', 'trajectory', 'recorder', 'params_file', 'package', 'executable',
     'parameters', 'report_window_s', 'metrics', '/**', '/plant', 'plant', 'ros__parameters',
     'u_limit_v', 'hysteresis_model', 'file', 'namespace', 'publish_clock', '/**/plant']),
    st.integers(-3, 3))
TREES = st.recursive(SCALARS, lambda children: st.one_of(
    st.lists(children, max_size=4), st.dictionaries(KEYS, children, max_size=5)),
    max_leaves=25)


def _one_line(error: Exception) -> None:
    text = str(error)
    assert text and '\n' not in text, text


@fuzzed(300)
@given(tree=TREES, where=st.sampled_from(['document', 'experiment', 'nodes', 'plant',
                                          'params_file', 'metrics', 'window']))
def test_if_an_experiment_file_is_random_yaml_then_the_loader_gives_one_line(tmp_path, tree,
                                                                           where):
    document = yaml.safe_load((CONFIG / 'experiments/circle_pid.yaml').read_text())
    section = document['experiment']
    if where == 'document':
        document = tree
    elif where == 'experiment':
        document['experiment'] = tree
    elif where == 'nodes':
        section['nodes'] = tree
    elif where == 'plant':
        section['nodes']['plant'] = tree
    elif where == 'params_file':
        section['nodes']['plant']['params_file'] = tree
    elif where == 'metrics':
        section['metrics'] = tree
    else:
        section['report_window_s'] = tree
    path = tmp_path / 'fuzz.yaml'
    try:
        path.write_text(yaml.safe_dump(document))
    except (yaml.YAMLError, ValueError):
        return      # not representable as YAML text
    try:
        load_experiment(path)
    except ConfigError as error:
        _one_line(error)


@fuzzed(300)
@given(tree=TREES, section=st.sampled_from(['document', 'node', 'shared', 'parameters']))
def test_if_a_params_file_is_random_yaml_then_both_checks_give_one_line(tmp_path, tree,
                                                                      section):
    document = {'document': tree, 'node': {'plant': tree},
                'shared': {'/**': {'ros__parameters': tree}},
                'parameters': {'plant': {'ros__parameters': tree}}}[section]
    path = tmp_path / 'fuzz.params.yaml'
    try:
        path.write_text(yaml.safe_dump(document))
    except (yaml.YAMLError, ValueError):
        return
    problem = params_file_problem(['--ros-args', '--params-file', str(path)])
    assert problem is None or '\n' not in problem
    try:
        params_file_values(path, 'plant', PLANT_PARAMETERS)
    except ConfigError as error:
        _one_line(error)


@fuzzed(300)
@given(content=st.binary(max_size=200))
def test_if_a_file_is_random_bytes_then_both_loaders_give_one_line(tmp_path, content):
    path = tmp_path / 'bytes.yaml'
    path.write_bytes(content)
    for load in (lambda: load_experiment(path),
                 lambda: params_file_values(path, 'plant', PLANT_PARAMETERS)):
        try:
            load()
        except ConfigError as error:
            _one_line(error)
    problem = params_file_problem(['--params-file', str(path)])
    assert problem is None or '\n' not in problem


@pytest.mark.nodes
@pytest.mark.parametrize('make', ['empty', 'directory', 'latin-1', 'missing',
                                  'huge duration'])
def test_if_run_experiment_gets_a_file_that_is_no_experiment_then_exit_2_and_nothing_written(
        tmp_path, make):
    path = tmp_path / 'experiment.yaml'
    if make == 'empty':
        path.write_text('')
    elif make == 'directory':
        path.mkdir()
    elif make == 'latin-1':
        path.write_bytes('experiment: {name: caf\xe9}\n'.encode('latin-1'))
    elif make == 'huge duration':
        path = experiment_copy(tmp_path, 'circle_pid', duration_s=HUGE,
                               output_dir=str(tmp_path / 'runs'))
    before = sorted(tmp_path.rglob('*'))
    result = subprocess.run([str(executable('pos_experiment', 'run_experiment')), str(path)],
                            capture_output=True, text=True, timeout=60, cwd=tmp_path)
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.returncode == 2 and len(lines) == 1, result.stderr
    assert str(path) in lines[0] and not result.stdout
    assert sorted(tmp_path.rglob('*')) == before
