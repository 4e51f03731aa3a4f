"""Live parameter changes of the loop node (``ros2 param set /loop controller.…``) while a
real-time run goes on: checked at once, applied at a step boundary, recorded at the step
they applied from, as the controller node records them."""

import subprocess

import numpy as np
import pytest
from rcl_interfaces.srv import SetParameters

from harness import executable, experiment_copy
from pos_analysis.signals import read_signals
from pos_analysis.summary import recorded_parameter_changes
from pos_common.message_constants import SOURCE_MVSTC, SOURCE_PID
from pos_common.topics import STATUS, TOPICS
from pos_pointing_msgs.msg import ExperimentStatus
from pos_recording.bag import BagReader

RUN = executable('pos_experiment', 'run_experiment')



@pytest.mark.long
def test_if_the_law_is_switched_live_then_it_applies_from_the_recorded_step(harness, tmp_path):
    """MVSTC at pace realtime for 2 s; at step 5000 or later ``controller.control_law`` :=
    'pid' is accepted, a negative rho and a read-only form are refused; the run records one
    ``parameter_change`` at the step boundary it applied at, and the drive's
    source is MVSTC's on every step before it and the PID's from it on."""
    experiment = experiment_copy(tmp_path, 'circle_mvstc_realtime', duration_s=2.0,
                                 report_window_s=[0.5, 2.0], output_dir=str(tmp_path / 'r'))
    process = subprocess.Popen([str(RUN), str(experiment), '--quiet', '--no-plots'],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                               start_new_session=True)
    try:
        node = harness.node
        steps = {'loop': 0}

        def on_status(status):
            if status.reporter == '/loop':
                steps['loop'] = max(steps['loop'], status.step)

        node.create_subscription(ExperimentStatus, STATUS, on_status, TOPICS[STATUS].qos)
        client = node.create_client(SetParameters, '/loop/set_parameters')
        harness.spin_until(lambda: client.service_is_ready(), 60, 'the loop node service')


        harness.spin_until(lambda: steps['loop'] >= 5000, 120, 'step 5000')
        assert harness.set_parameters(client, {'controller.control_law': 'pid'})[0].successful
        refused = harness.set_parameters(client, {'controller.mvstc.rho': -1.0})[0]
        assert not refused.successful and 'controller.mvstc.rho' in refused.reason
        assert not harness.set_parameters(
            client, {'controller.mvstc.form': 'implicit'})[0].successful
        output, _ = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 0, output
    bag = next(p for p in (tmp_path / 'r').glob('*/*') if p.is_dir() and p.name != 'logs')
    changes = recorded_parameter_changes(bag)
    assert [(node, text) for _, node, text in changes] == [('/loop', 'control_law: mvstc -> pid')]
    # The two refusals are in the record too, as refused inputs (as after the controller's)
    refusals = [item.message.text for item in BagReader(bag).messages(['/pos/events'])
                if item.message.code == 'input_rejected' and 'live set' in item.message.text]
    assert [text.split(' was refused')[0] for text in refusals] == [
        'a live set controller.mvstc.rho := -1.0', 'a live set controller.mvstc.form := implicit']
    step = changes[0][0]
    # At the step boundary the running kernel returned at for it (any step, since the loop
    # no longer waits for a block's end); the sources below pin it to the step.
    assert step >= 5000
    source = read_signals(bag).command['source'][:, 0]
    assert np.all(source[:step] == SOURCE_MVSTC) and np.all(source[step:] == SOURCE_PID)
