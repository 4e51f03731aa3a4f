"""The controller node in this process, driven by calling its callbacks: what it does with
inputs before its start signal and after its last step, and what its start costs.

No run and no other process: the node is created in a context of its own, given its start
signal as the orchestrator's status, and fed measurements (serialized, as its raw
subscription gets them) and reference chunks directly. The whole lockstep through the
separate processes is in test_hostile.py and test_experiment.py.
"""

import time

import numpy as np
import pytest
import rclpy
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message

from harness import ROOT
from pos_common.topics import EVENTS
from pos_controller import controller_node, supervisor
from pos_controller.laws import make_control_law
from pos_pointing_msgs.msg import ExperimentStatus, ReferenceChunk, TiltMeasurement

TOKEN = 4242


@pytest.fixture
def make_controller(monkeypatch):
    """``make(params_file, token=TOKEN, namespace=None)``: a ControllerNode in a context of
    its own, started by the orchestrator (POS_RUN_TOKEN = token) or, with token 0, by
    hand; destroyed afterwards."""
    made = []

    def make(params_file, token=TOKEN, namespace=None):
        if token:
            monkeypatch.setenv('POS_RUN_TOKEN', str(token))
        else:
            monkeypatch.delenv('POS_RUN_TOKEN', raising=False)
        context = rclpy.context.Context()
        rclpy.init(context=context, args=['--ros-args', '--params-file', str(params_file)])
        options = dict(controller_node.NODE_OPTIONS, context=context)
        if namespace:
            options['namespace'] = namespace
        monkeypatch.setattr(controller_node, 'NODE_OPTIONS', options)
        node = controller_node.ControllerNode()
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        made.append((context, executor, node))
        return node, executor

    yield make
    for context, executor, node in made:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def _start(node, executor, total_steps: int, token: int = TOKEN) -> None:
    """Give the node its start signal (as the orchestrator's RUNNING status) and spin until
    its start gate has passed."""
    signal = ExperimentStatus(reporter='/orchestrator', state=ExperimentStatus.STATE_RUNNING,
                              run_token=token, nodes=[node.get_fully_qualified_name()],
                              total_steps=total_steps, step_period_s=1e-4, experiment='t')
    node.member._on_status(signal)
    deadline = time.monotonic() + 30
    while node.law is None:
        assert time.monotonic() < deadline, 'the start gate never opened'
        executor.spin_once(timeout_sec=0.01)


def _measurement(step: int, token: int = TOKEN) -> bytes:
    return serialize_message(TiltMeasurement(run_token=token, step=step,
                                             theta_x_rad=1e-6, theta_y_rad=-1e-6))


def _chunk(token: int = TOKEN, start_step: int = 0, steps: int = 50) -> ReferenceChunk:
    return ReferenceChunk(run_token=token, start_step=start_step, step_period_s=1e-4,
                          theta_x_rad=[1e-5] * steps, theta_y_rad=[0.0] * steps)


@pytest.mark.parametrize('token', [TOKEN, 0], ids=['started by the orchestrator', 'by hand'])
def test_if_inputs_arrive_before_the_start_then_measurements_are_checked_and_bounded_as_chunks(
        make_controller, monkeypatch, token):
    """Before its start signal the controller keeps what it will need, but a stranger's
    measurement (another run token, when the orchestrator gave the node its run's) is
    refused at once and counted, as a chunk is; and it keeps no more than a bound of either
    (a flood cannot grow its memory), the rest refused and counted. A node started by hand
    cannot tell the stranger's before its signal gives the token: it keeps them, and refuses
    them then. What it kept of the run is answered once the run starts."""
    monkeypatch.setattr(controller_node, 'MAX_EARLY_INPUTS', 5)
    node, executor = make_controller(ROOT / 'config/controller_pid.yaml', token=token)
    node._on_measurement(_measurement(0, token=999))
    node._on_reference(_chunk(token=999, start_step=0))
    strangers = {'token': 1, 'reference_token': 1}
    assert dict(node.rejections.counts) == (strangers if token else {})
    for step in range(8):
        node._on_measurement(_measurement(step))
    for index in range(7):
        node._on_reference(_chunk(start_step=50 * index))
    kept = 5 if token else 4        # by hand, the stranger's took a place
    assert dict(node.rejections.counts) == {**(strangers if token else {}),
                                            'early_measurement': 8 - kept,
                                            'early_reference': 7 - kept}
    _start(node, executor, total_steps=100)
    assert node.member.step == kept                    # steps 0 .. kept - 1 answered
    assert dict(node.rejections.counts) == {**strangers, 'early_measurement': 8 - kept,
                                            'early_reference': 7 - kept}


def test_if_the_controller_starts_then_the_law_it_checked_is_the_one_it_runs(make_controller,
                                                                              monkeypatch):
    """The law the node checks its parameters with is the one it runs: its state is built
    once, not again at the start signal; and the law starts from the same numbers as one
    built afresh."""
    builds = []
    build = supervisor.supervised_state
    monkeypatch.setattr(supervisor, 'supervised_state',
                        lambda *args: builds.append(args) or build(*args))
    node, executor = make_controller(ROOT / 'config/controller_mvstc.yaml')
    assert len(builds) == 1                 # the node checked its parameters by building one
    fresh = make_control_law(node.values, 1e-4)
    assert len(builds) == 2
    _start(node, executor, total_steps=100)
    assert len(builds) == 2                 # and ran that one: nothing built at the start
    ours, theirs = node.law.estimates(), fresh.estimates()
    assert np.array_equal(ours.parameters, theirs.parameters)
    assert np.array_equal(ours.covariance_diagonal, theirs.covariance_diagonal)


def test_if_a_parameter_is_set_after_the_last_step_then_it_is_refused_as_the_run_is_over(
        make_controller):
    """A ``ros2 param set`` after the run's last step changes nothing any step will see:
    refused, with the reason, and no parameter_change event (it would be recorded as a
    live change from a step that never runs)."""
    node, executor = make_controller(ROOT / 'config/controller_pid.yaml')
    _start(node, executor, total_steps=3)
    node._on_reference(_chunk())
    for step in range(3):
        node._on_measurement(_measurement(step))
    assert node.member.state == ExperimentStatus.STATE_FINISHED
    events = node.outputs.counts()[EVENTS]
    (result,) = node.set_parameters([Parameter('pid_x.kd_v_s_per_rad', value=2.0)])
    assert not result.successful and 'the run is over' in result.reason, result.reason
    assert node.get_parameter('pid_x.kd_v_s_per_rad').value == 1.13
    assert node.outputs.counts()[EVENTS] == events


def test_if_a_bad_value_is_set_while_running_then_it_is_refused_and_recorded(make_controller):
    """A ``ros2 param set`` out of the spec's range while running is refused by rclpy's
    range check before the node's on-set callback runs, leaves the parameter as it was, and
    is in the record all the same: one refused input of kind ``parameter_set`` at the step
    it would have applied from, naming the parameter and the value. A good set after it is
    a parameter change, and not a refusal."""
    node, executor = make_controller(ROOT / 'config/controller_pid.yaml')
    _start(node, executor, total_steps=100)
    node._on_reference(_chunk())
    for step in range(3):
        node._on_measurement(_measurement(step))
    events = node.outputs.counts()[EVENTS]
    (result,) = node.set_parameters([Parameter('pid_x.kd_v_s_per_rad', value=-1.0)])
    assert not result.successful
    assert node.get_parameter('pid_x.kd_v_s_per_rad').value == 1.13
    assert dict(node.rejections.counts) == {'parameter_set': 1}
    assert node.outputs.counts()[EVENTS] == events + 1
    (result,) = node.set_parameters([Parameter('pid_x.kd_v_s_per_rad', value=2.0)])
    assert result.successful and dict(node.rejections.counts) == {'parameter_set': 1}
    assert node.outputs.counts()[EVENTS] == events + 2      # the change


def test_if_a_node_started_by_hand_is_namespaced_then_its_ready_line_names_its_status_topic(
        make_controller, capfd):
    """The line a node started by hand logs names the status topic it actually listens on,
    under its namespace."""
    make_controller(ROOT / 'config/controller_pid.yaml', token=0, namespace='/stage_q')
    logged = capfd.readouterr().err
    assert 'waiting for a start signal on /stage_q/pos/status ' in logged, logged
