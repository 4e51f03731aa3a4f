"""MVSTC through the separate nodes: live retuning by service. (The circle end to end, bit
for bit with the ROS-free loop, is in test_hostile.py, under a stranger's flood.)"""

import contextlib
import io
import signal
import subprocess
from pathlib import Path

import numpy as np
from rcl_interfaces.srv import GetParameters, SetParameters, SetParametersAtomically
from rclpy.parameter import Parameter

from harness import executable, experiment_copy
from pos_analysis.signals import read_signals
from pos_analysis.summarize import main as summarize_main
from pos_analysis.summary import load_signals, recorded_parameter_changes
from pos_recording.bag import BagReader
from pos_pointing_msgs.msg import DriveCommand, ExperimentStatus

RUN = executable('pos_experiment', 'run_experiment')



def test_if_parameters_are_set_by_service_mid_run_then_they_apply_or_are_refused(
        harness, tmp_path):
    """The SetParameters service ros2 param set calls: switch to PID and back, bad rho. The
    run is under a namespace (/tuned): its services and topics are there, and summarize and
    rerun map the recorded names back (the rerun runs under it again)."""
    experiment = experiment_copy(tmp_path, 'circle_mvstc', duration_s=0.6,
                                 report_window_s=[0.1, 0.6], output_dir=str(tmp_path / 'r'),
                                 namespace='/tuned', publish_clock=True)
    process = subprocess.Popen([str(RUN), str(experiment), '--quiet', '--no-plots'],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                               start_new_session=True)
    try:
        node = harness.node
        steps = {'plant': 0}

        def on_status(status):
            if status.reporter == '/tuned/plant':
                steps['plant'] = max(steps['plant'], status.step)

        from pos_common.topics import STATUS, TOPICS
        node.create_subscription(ExperimentStatus, '/tuned' + STATUS, on_status,
                                 TOPICS[STATUS].qos)
        client = node.create_client(SetParameters, '/tuned/controller/set_parameters')
        harness.spin_until(lambda: client.service_is_ready(), 60, 'the controller service')


        # 4,000 steps after the second wait for the calls below (as many as at 0.8 s).
        harness.spin_until(lambda: steps['plant'] >= 1000, 120, 'step 1000')
        assert harness.set_parameters(client, {'control_law': 'pid'})[0].successful
        harness.spin_until(lambda: steps['plant'] >= 2000, 120, 'step 2000')
        refused = harness.set_parameters(client, {'mvstc.rho': -1.0})[0]
        assert not refused.successful
        # rclpy checks the declared range before the node's callback sees the value
        assert 'mvstc.rho' in refused.reason and 'out of range' in refused.reason
        read_only = harness.set_parameters(client, {'mvstc.form': 'implicit'})[0]
        assert not read_only.successful
        # already PID: no change
        assert harness.set_parameters(client, {'control_law': 'pid'})[0].successful
        # All or nothing: a good rho with a refused law leaves both as they were.
        atomic = node.create_client(SetParametersAtomically,
                                    '/tuned/controller/set_parameters_atomically')
        harness.spin_until(atomic.service_is_ready, 30, 'the atomic service')
        refused_atomically = harness.call(atomic, SetParametersAtomically.Request(parameters=[
            Parameter('mvstc.rho', value=7.0).to_parameter_msg(),
            Parameter('control_law', value='open_loop').to_parameter_msg()]),
            'the SetParametersAtomically answer').result
        assert not refused_atomically.successful
        assert "'control_law' = 'open_loop'" in refused_atomically.reason
        getter = node.create_client(GetParameters, '/tuned/controller/get_parameters')
        harness.spin_until(getter.service_is_ready, 30, 'the get service')
        rho, law = harness.call(getter,
                                GetParameters.Request(names=['mvstc.rho', 'control_law']),
                                'the GetParameters answer').values
        assert (rho.double_value, law.string_value) == (10.0, 'pid')
        assert harness.set_parameters(
            client, {'mvstc.rho': 5.0, 'control_law': 'mvstc'})[0].successful
        output, _ = process.communicate(timeout=120)
        assert process.returncode == 0, output
    finally:
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
            process.wait(timeout=30)
    bag = next(Path(tmp_path / 'r').glob('circle_mvstc-*/circle_mvstc'))
    sources = read_signals(bag).command['source'][:, 0].tolist()
    switches = [k for k in range(1, len(sources)) if sources[k] != sources[k - 1]]
    assert sources[0] == DriveCommand.SOURCE_MVSTC and sources[-1] == DriveCommand.SOURCE_MVSTC
    assert len(switches) == 2 and 1000 <= switches[0] < switches[1]
    assert sources[switches[0]] == DriveCommand.SOURCE_PID
    codes = [item.message.code for item in BagReader(bag).messages(['/pos/events'])]
    assert codes.count('law_switch') == 2
    # pid, rho 5.0, mvstc; not the refused ones, not pid again, nothing of the atomic
    assert codes.count('parameter_change') == 3
    # The live changes are part of the record: summarize lists them, and rerun applies them
    # at the same steps, so the re-run equals the run bit for bit.
    changes = recorded_parameter_changes(bag)
    assert [text for _, _, text in changes] == ['control_law: mvstc -> pid',
                                                'mvstc.rho: 10.0 -> 5.0',
                                                'control_law: pid -> mvstc']
    assert changes[0][0] == switches[0] and changes[2][0] == switches[1]
    # summarize's entry point in this process (its executable: test_experiment.py)
    listing = io.StringIO()
    with contextlib.redirect_stdout(listing):
        assert summarize_main([str(bag)]) == 0
    assert f'live change   /controller from step {changes[1][0]}' in listing.getvalue()
    again_dir = tmp_path / 'again'
    result = subprocess.run([str(executable('pos_experiment', 'rerun')), str(bag),
                             '--output-dir', str(again_dir), '--quiet', '--no-plots'],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    # rerun compares by itself: the same machine, the same numbers
    assert "machine       the same as the recording's" in result.stdout
    assert 'numbers       bit for bit (6000 steps' in result.stdout
    (again,) = again_dir.glob('circle_mvstc-*/circle_mvstc')
    assert [(s, t) for s, _, t in recorded_parameter_changes(again)] == \
        [(s, t) for s, _, t in changes]
    original, repeated = load_signals(bag), load_signals(again)
    for name, values in original.items():
        assert len(values) == 6000 and np.array_equal(repeated[name], values), name
    fields = {'/pos/reference': lambda m: (m.start_step, list(m.theta_x_rad),
                                           list(m.theta_y_rad)),
              '/clock': lambda m: (m.clock.sec, m.clock.nanosec)}
    for topic, plain in fields.items():      # the messages too, all but the run's token
        first, second = ([plain(item.message) for item in BagReader(b).messages([topic])]
                         for b in (bag, again))
        assert len(first) > 0 and first == second, topic
