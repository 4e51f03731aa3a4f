"""The plant, MVSTC and the PID tuning from a stage-model file (issue 29, item 3), and the
experiment file's ``model:`` key.

Known answers: a model file is Eq. 27 in another form (DC gain, natural frequency, damping
ratio), so a file of Eq. 27 with each path's factors applied is, to rounding, the stage the
plant's ``path_*_scale`` make and the CARMA fit of that stage; the default (no file) is Eq. 27
bit for bit (test_simulation, the oracles and test_experiment compare the shipped numbers)."""

import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from harness import ROOT, experiment_copy
from pos_common.errors import ConfigError
from pos_common.param_spec import params_file_values
from pos_controller.laws import make_control_law, mvstc_config
from pos_controller.mvstc import mvstc_state
from pos_controller.parameters import PARAMETERS
from pos_plant_sim.plant import StagePlant, plant_config_from_file
from pos_simulation.errors import ExperimentConfigError
from pos_simulation.experiment import load_experiment
from pos_simulation.simulation import run_experiment
from pos_stage_model.carma import fit_initial_model
from pos_stage_model.model import (EQ27_PATHS_URAD, PATHS, PathScales, eq27_model,
                                   loaded_model, scaled_model)
from pos_stage_model.model_file import (ModelPath, StageModelFile, eq27_model_file,
                                        nominal_stage, write_model_file)

TS = 1e-4
CONFIG = ROOT / 'config'
SCALES = PathScales((1.2, 0.9, 1.1, 0.8), (0.95, 1.0, 1.05, 0.8), (1.0, 1.3, 0.9, 1.1))


def scaled_file(tmp_path, scales=SCALES, mounted=False, name='stage.yaml'):
    """Eq. 27 with ``scales`` applied, as a model file (DC gain, fn, ζ per path)."""
    micro = scaled_model(eq27_model(1.0), scales)
    model = StageModelFile({n: ModelPath.from_path(micro.paths[n]) for n in PATHS}, mounted)
    return write_model_file(tmp_path / name, model)


def mvstc_values(**overrides):
    return params_file_values([CONFIG / 'controller_pid.yaml', CONFIG / 'controller_mvstc.yaml'],
                              'controller', PARAMETERS, overrides)


def test_if_no_model_file_is_given_then_the_stage_is_eq27_exactly():
    assert nominal_stage('') == eq27_model()
    assert nominal_stage('', 1.0).paths == {
        name: type(path)(path.gain * 1.0, path.a1, path.a0)
        for name, path in EQ27_PATHS_URAD.items()}


def test_if_the_plant_takes_a_scaled_eq27_file_then_it_is_the_scaled_plant(tmp_path):
    """The same stage two ways: Eq. 27 with path_*_scale, and that stage written to a model
    file; the 0.5 s responses to the same random drive agree to rounding (1e-9 of the
    peak), noise, hysteresis and all."""
    path = scaled_file(tmp_path)
    by_scales = plant_config_from_file(CONFIG / 'plant.yaml', TS, seed=3, overrides={
        'path_gain_scale': list(SCALES.gain), 'path_frequency_scale': list(SCALES.frequency),
        'path_damping_scale': list(SCALES.damping)})
    by_file = plant_config_from_file(CONFIG / 'plant.yaml', TS, seed=3,
                                     overrides={'model_file': str(path)})
    u = np.random.default_rng(4).uniform(-2.0, 2.0, (5000, 2))
    expected = StagePlant(by_scales).simulate(u, measured=True)
    got = StagePlant(by_file).simulate(u, measured=True)
    assert np.max(np.abs(got - expected)) <= 1e-9 * np.max(np.abs(expected))
    default = StagePlant(plant_config_from_file(CONFIG / 'plant.yaml', TS, seed=3))
    assert np.max(np.abs(default.simulate(u, measured=True) - expected)) > 0.05 * np.max(
        np.abs(expected))                       # the file is not ignored


def test_if_mvstc_takes_a_model_file_then_its_initial_model_is_that_stages_fit(tmp_path):
    """θ0 of the file's stage is fit_initial_model of the scaled stage (µrad, V); the standby
    candidate the file's stage scaled to the loaded frequency; Eq. 27's own file gives the
    default θ0 to the fit's rounding."""
    path = scaled_file(tmp_path)
    micro = scaled_model(eq27_model(1.0), SCALES)
    state = mvstc_state(mvstc_config(mvstc_values(**{'mvstc.model_file': str(path)})), TS)
    np.testing.assert_allclose(state.theta, fit_initial_model(TS, model=micro), rtol=1e-9,
                               atol=1e-12)
    np.testing.assert_allclose(state.standby_theta,
                               fit_initial_model(TS, model=loaded_model(micro, 87.0)),
                               rtol=1e-9, atol=1e-12)
    eq27 = write_model_file(tmp_path / 'eq27.yaml', eq27_model_file())
    default = mvstc_state(mvstc_config(mvstc_values()), TS)
    from_file = mvstc_state(mvstc_config(mvstc_values(**{'mvstc.model_file': str(eq27)})), TS)
    np.testing.assert_allclose(from_file.theta, default.theta, rtol=1e-9, atol=1e-12)
    assert not np.allclose(state.theta, default.theta, rtol=1e-3)


def test_if_mvstc_takes_a_loaded_model_file_then_it_starts_from_it_and_keeps_the_unloaded_standby(
        tmp_path):
    loaded_micro = loaded_model(scaled_model(eq27_model(1.0), SCALES), 90.0)
    model = StageModelFile({n: ModelPath.from_path(loaded_micro.paths[n]) for n in PATHS}, True)
    path = write_model_file(tmp_path / 'loaded.yaml', model)
    values = mvstc_values(**{'mvstc.initial_model': 'zoh_fit_loaded',
                             'mvstc.loaded_model_file': str(path)})
    state = mvstc_state(mvstc_config(values), TS)
    np.testing.assert_allclose(state.theta, fit_initial_model(TS, model=loaded_micro),
                               rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(state.standby_theta, fit_initial_model(TS), rtol=1e-9,
                               atol=1e-12)
    # Started unloaded, the loaded file is the standby candidate.
    standby = mvstc_state(mvstc_config(mvstc_values(**{'mvstc.loaded_model_file': str(path)})),
                          TS).standby_theta
    np.testing.assert_allclose(standby, fit_initial_model(TS, model=loaded_micro), rtol=1e-9,
                               atol=1e-12)


@pytest.mark.parametrize('parameter, mounted, expected', [
    ('mvstc.model_file', True, "parameter 'mvstc.model_file' = '"),
    ('mvstc.loaded_model_file', False, "parameter 'mvstc.loaded_model_file' = '"),
])
def test_if_a_model_file_describes_the_other_stage_then_one_line_says_which_it_takes(
        tmp_path, parameter, mounted, expected):
    path = scaled_file(tmp_path, mounted=mounted)
    with pytest.raises(ConfigError) as error:
        make_control_law(mvstc_values(**{'control_law': 'mvstc', parameter: str(path)}), TS)
    message = str(error.value)
    assert message.startswith(expected) and 'antenna_mounted' in message
    assert str(path) in message and '\n' not in message


def _bad_file(tmp_path, field, value):
    """A scaled model file with path xx's ``field`` set to ``value`` (YAML text)."""
    path = scaled_file(tmp_path)
    document = yaml.safe_load(path.read_text())
    document['model']['paths']['xx'][field] = yaml.safe_load(value)
    path.write_text(yaml.safe_dump(document))
    return path


@pytest.mark.parametrize('field, value, allowed', [
    ('damping_ratio', '-0.01', 'a number in [1e-5, 10]'),
    ('natural_frequency_hz', 'fast', 'a number in [0.1, 1e5] Hz'),
    ('dc_gain_urad_per_v', '0', 'not 0'),
])
def test_if_a_model_file_has_a_bad_value_then_plant_and_mvstc_name_file_field_value_allowed(
        tmp_path, field, value, allowed):
    path = _bad_file(tmp_path, field, value)
    for build in (lambda: plant_config_from_file(CONFIG / 'plant.yaml', TS,
                                                 overrides={'model_file': str(path)}),
                  lambda: mvstc_config(mvstc_values(**{'mvstc.model_file': str(path)}))):
        with pytest.raises(ConfigError) as error:
            build()
        message = str(error.value)
        assert str(path) in message and f'xx.{field} = ' in message and value in message
        assert allowed in message and '\n' not in message


def test_if_the_plant_is_given_a_loaded_model_file_then_one_line_says_it_takes_the_unloaded(
        tmp_path):
    with pytest.raises(ConfigError, match=r"model_file' = .*antenna_mounted = true: .*unloaded"):
        plant_config_from_file(CONFIG / 'plant.yaml', TS, overrides={
            'model_file': str(scaled_file(tmp_path, mounted=True))})


def test_if_the_printed_initial_model_is_asked_for_with_a_file_then_one_line_refuses(tmp_path):
    with pytest.raises(ConfigError, match="'eq30_printed' is the paper's printed model"):
        mvstc_config(mvstc_values(**{'mvstc.initial_model': 'eq30_printed',
                                     'mvstc.model_file': str(scaled_file(tmp_path))}))


def test_if_an_experiment_names_a_model_then_the_ros_free_loop_starts_mvstc_from_it(tmp_path):
    """``model:`` relative to the project root or absolute; it becomes the controller's
    mvstc.model_file (the orchestrator passes the same node parameters), and the run's law
    starts from that stage's fit."""
    path = scaled_file(tmp_path)
    experiment = experiment_copy(tmp_path, 'circle_mvstc', model=str(path), duration_s=0.05,
                                 report_window_s=[0.0, 0.05])
    config = load_experiment(experiment)
    assert config.model_file == path.resolve()
    assert config.nodes['controller'].parameters == {'mvstc.model_file': str(path.resolve())}
    law = run_experiment(config, duration_s=TS).law        # one step: Θ barely moved
    micro = scaled_model(eq27_model(1.0), SCALES)
    fitted = fit_initial_model(TS, model=micro)
    np.testing.assert_allclose(law.theta[:6], fitted[:6], rtol=1e-3)
    assert not np.allclose(law.theta[:6], fit_initial_model(TS)[:6], rtol=1e-2)
    loaded = scaled_file(tmp_path, mounted=True, name='loaded.yaml')
    config = load_experiment(experiment_copy(tmp_path, 'circle_mvstc', model=str(loaded)))
    assert config.nodes['controller'].parameters == {
        'mvstc.loaded_model_file': str(loaded.resolve())}


@pytest.mark.parametrize('model, expected', [
    ('missing.yaml', "model = '"),
    ('', 'expected the path of a stage-model file'),
])
def test_if_an_experiments_model_is_missing_or_no_path_then_one_line_names_it(
        tmp_path, model, expected):
    experiment = experiment_copy(tmp_path, 'circle_mvstc', model=model)
    with pytest.raises(ExperimentConfigError) as error:
        load_experiment(experiment)
    assert expected in str(error.value) and '\n' not in str(error.value)


def test_if_an_experiments_model_has_a_bad_value_then_one_line_names_file_and_field(tmp_path):
    path = _bad_file(tmp_path, 'damping_ratio', '-0.01')
    with pytest.raises(ExperimentConfigError) as error:
        load_experiment(experiment_copy(tmp_path, 'circle_mvstc', model=str(path)))
    message = str(error.value)
    assert 'model:' in message and str(path) in message and 'xx.damping_ratio = -0.01' in message


@pytest.mark.parametrize('given', ['model:', '--model'])
def test_if_run_experiment_gets_a_bad_model_then_exit_2_one_line_nothing_written(tmp_path,
                                                                                given):
    from harness import executable
    path = _bad_file(tmp_path, 'damping_ratio', '-0.01')
    section = {'model': str(path)} if given == 'model:' else {}
    experiment = experiment_copy(tmp_path, 'circle_mvstc', output_dir=str(tmp_path / 'runs'),
                                 **section)
    option = ['--model', str(path)] if given == '--model' else []
    result = subprocess.run([str(executable('pos_experiment', 'run_experiment')),
                             str(experiment), *option], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 2
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and 'xx.damping_ratio = -0.01' in lines[0], lines
    assert not (tmp_path / 'runs').exists() or not list((tmp_path / 'runs').iterdir())


def test_if_tune_pid_gets_a_bad_model_then_exit_2_and_one_line(tmp_path):
    path = _bad_file(tmp_path, 'damping_ratio', '-0.01')
    result = subprocess.run([sys.executable, str(ROOT / 'tools' / 'tune_pid.py'), '--model',
                             str(path)], capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith('tune_pid: --model: model file')
    assert 'xx.damping_ratio = -0.01' in lines[0]


@pytest.mark.nodes
def test_if_an_experiment_names_a_model_then_the_nodes_run_it_as_the_ros_free_loop(tmp_path):
    """The orchestrator honours ``model:`` as the ROS-free loop does: 0.05 s of the MVSTC
    circle from a model file (MVSTC started from a stage 20 % stiffer than Eq. 27 on x)
    through the nodes, the recording equal to the ROS-free run bit for bit, and not equal
    to the run without the file; the bag keeps the file, which a re-run reads."""
    from harness import decode_with_rosbags
    from pos_experiment.orchestrator import Orchestrator
    from pos_simulation.simulation import simulate_experiment
    path = scaled_file(tmp_path)
    experiment = experiment_copy(tmp_path, 'circle_mvstc', model=str(path), duration_s=0.05,
                                 report_window_s=[0.0, 0.05], output_dir=str(tmp_path / 'runs'))
    config = load_experiment(experiment)
    result = Orchestrator(config, progress=None).run()
    assert result.ok, result.failure
    decoded = decode_with_rosbags(result.bag_dir)
    data, _ = simulate_experiment(config)
    np.testing.assert_array_equal(decoded['u'], data.u_v)
    np.testing.assert_array_equal(decoded['measured'], data.measured_rad)
    without, _ = simulate_experiment(_without_model(config))
    assert not np.array_equal(without.u_v, data.u_v)
    # The bag holds the model file itself: with the file gone, the configuration a re-run
    # extracts from the bag reads the stored copy and runs the same numbers.
    from pos_experiment.rerun import extract_configuration
    from pos_recording.bag import BagReader
    text = path.read_text()
    assert BagReader(result.bag_dir).experiment_record[
        'models/controller/mvstc.model_file'] == text
    path.unlink()
    again = load_experiment(extract_configuration(result.bag_dir, tmp_path / 'rerun.config'))
    copy = Path(again.nodes['controller'].parameters['mvstc.model_file'])
    assert copy != path and copy.read_text() == text
    repeated, _ = simulate_experiment(again)
    np.testing.assert_array_equal(repeated.u_v, data.u_v)


def _without_model(config):
    """``config`` with the controller's model-file parameters removed."""
    spec = config.nodes['controller']
    parameters = {k: v for k, v in spec.parameters.items()
                  if k not in ('mvstc.model_file', 'mvstc.loaded_model_file')}
    return replace(config, nodes={**config.nodes, 'controller': replace(
        spec, parameters=parameters)})
