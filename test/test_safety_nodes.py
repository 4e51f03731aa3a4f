"""The safety step in the controller node: the nodes' run equals the ROS-free loop's bit
for bit through a trip, its ramp and the 0 V after it, and the events name the cause."""

import subprocess

import numpy as np
import pytest

from harness import decode_with_rosbags, executable, experiment_copy
from pos_recording.bag import BagReader
from pos_simulation.experiment import load_experiment
from pos_simulation.simulation import run_experiment

RUN = executable('pos_experiment', 'run_experiment')
pytestmark = pytest.mark.nodes


def test_if_the_envelope_trips_in_the_nodes_then_they_ramp_as_the_ros_free_loop(tmp_path):
    """circle_pid_loaded for 0.05 s (its trip at step 34, the ramp done at step 57): the
    recorded drive and true tilt equal the ROS-free loop's held at 0 V after the ramp, bit
    for bit; a safety_stop event names the envelope at step 34, safety_ramp_done follows;
    the run ends with 'stopped safely at t = 0.0034 s', exit 0, as its file expects."""
    experiment = experiment_copy(tmp_path, 'circle_pid_loaded', duration_s=0.05,
                                 report_window_s=[0.0, 0.05],
                                 output_dir=str(tmp_path / 'runs'))
    result = subprocess.run([str(RUN), str(experiment), '--quiet', '--no-plots'],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    assert result.stderr.strip().splitlines()[-1] == (
        'run_experiment: stopped safely at t = 0.0034 s: tilt_envelope (axis y, 1326 urad), '
        'the drive at 0 V from t = 0.0057 s'), result.stderr
    assert 'complete      the recording holds every message' in result.stdout
    (bag,) = (tmp_path / 'runs').glob('circle_pid_loaded-*/circle_pid_loaded')
    recorded = decode_with_rosbags(bag)
    stopped = run_experiment(load_experiment(experiment))      # ends with the ramp
    done = stopped.data.truth_steps - 1
    assert stopped.trip.step == 34 and done == 57
    expected = run_experiment(load_experiment(experiment), hold_after_ramp_s=1.0)
    assert expected.data.truth_steps == 500
    assert np.array_equal(recorded['u'], expected.data.u_v)
    assert np.array_equal(recorded['truth'], expected.data.truth_rad)
    assert np.all(recorded['u'][done:] == 0.0) and np.all(recorded['u'][done - 1] != 0.0)
    events = [(item.message.step, item.message.code, item.message.text)
              for item in BagReader(bag).messages(['/pos/events'])
              if item.message.code.startswith('safety')]
    assert [(step, code) for step, code, _ in events] == [
        (34, 'safety_stop'), (done, 'safety_ramp_done')]
    assert events[0][2].startswith('safety stop: tilt_envelope (axis y, ')


def test_if_an_experiment_not_expecting_it_stops_safely_then_it_fails_in_one_line(tmp_path):
    """The same run without ``expect: stopped_safely``: exit 1 and one line naming the
    cause; the recording still complete."""
    experiment = experiment_copy(tmp_path, 'circle_pid_loaded', duration_s=0.02,
                                 report_window_s=[0.0, 0.02], expect='completes',
                                 output_dir=str(tmp_path / 'runs'))
    result = subprocess.run([str(RUN), str(experiment), '--quiet', '--no-plots'],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 1, result.stdout + result.stderr
    lines = [line for line in result.stderr.splitlines() if line.startswith('run_experiment')]
    assert lines == ['run_experiment: SAFETY STOP at t = 0.0034 s: tilt_envelope (axis y, '
                     '1326 urad), the drive at 0 V from t = 0.0057 s'], result.stderr
    assert 'complete      the recording holds every message' in result.stdout
