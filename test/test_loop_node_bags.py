"""PlantSamples' deadline fields in recordings: a real-time run's blocks carry them, and a
recording made before they existed (PlantSamples without ``lateness_ns`` and ``missed``)
still reads, its summary without a deadline section, like a lockstep run's."""

import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from pos_analysis.signals import read_signals
from pos_analysis.summary import format_summary, load_run, summarize
from pos_recording.bag import EXPERIMENT_RECORD, qos_to_yaml
from pos_recording.bag_writer import BagWriter
from pos_recording.msgdefs import MessageDefinitions

QOS = qos_to_yaml('keep_all', 0, 'reliable', 'volatile')
PLANT = 'pos_pointing_msgs/msg/PlantSamples'
COMMAND = 'pos_pointing_msgs/msg/ControllerSamples'
REFERENCE = 'pos_pointing_msgs/msg/ReferenceChunk'
STEPS = 20


class _Definitions(MessageDefinitions):
    """The installed definitions, PlantSamples as it was before the deadline fields."""

    def __init__(self, old: bool):
        super().__init__()
        self.old = old

    def text(self, type_name: str) -> str:
        text = super().text(type_name)
        if self.old and type_name == PLANT:
            text = text[:text.index('# Deadlines of a real-time run')]
        return text


def _write(path, old: bool, lateness=None, missed=None):
    """A recording of STEPS steps: plant and controller blocks and the reference."""
    definitions = _Definitions(old)
    store = get_typestore(Stores.ROS2_JAZZY)
    for name in (PLANT, COMMAND, REFERENCE):
        store.register(get_types_from_msg(definitions.text(name), name))
    Header = store.types['std_msgs/msg/Header']
    Time = store.types['builtin_interfaces/msg/Time']
    header = Header(stamp=Time(sec=0, nanosec=0), frame_id='')
    steps = np.arange(STEPS, dtype=float)
    theta = 1e-6 * steps
    f64 = {'dtype': np.float64}
    plant = dict(
        header=header, run_token=7, start_step=0, step_period_s=1e-4,
        theta_x_rad=theta, theta_y_rad=-theta, omega_x_rad_s=np.zeros(STEPS, **f64),
        omega_y_rad_s=np.zeros(STEPS, **f64), u_applied_x_v=np.zeros(STEPS, **f64),
        u_applied_y_v=np.zeros(STEPS, **f64), stack_voltage_v=np.full(4 * STEPS, 60.0),
        hysteresis_state=np.zeros(0, **f64), hysteresis_size=0, hysteresis_layout='',
        antenna_loaded=np.zeros(STEPS, dtype=bool), disturbance_x_rad=np.zeros(STEPS, **f64),
        disturbance_y_rad=np.zeros(STEPS, **f64), measured_x_rad=theta, measured_y_rad=-theta,
        sensor_displacement_m=np.zeros(4 * STEPS, **f64), sensor_layout='x_a,x_b,y_a,y_b',
        rejected_kinds=[], rejected_counts=np.zeros(0, dtype=np.uint64))
    if not old:
        plant.update(lateness_ns=np.asarray(lateness, dtype=np.int64),
                     missed=np.asarray(missed, dtype=bool))
    empty = np.zeros(0, **f64)
    command = dict(
        header=header, run_token=7, start_step=0, step_period_s=1e-4,
        u_x_v=np.ones(STEPS, **f64), u_y_v=-np.ones(STEPS, **f64),
        saturated_x=np.zeros(STEPS, dtype=bool), saturated_y=np.zeros(STEPS, dtype=bool),
        source=np.ones(STEPS, dtype=np.uint8), diagnostics_step=np.zeros(0, dtype=np.uint64),
        health=np.zeros(0, dtype=np.uint8), reference_x_rad=empty, reference_y_rad=empty,
        measured_x_rad=empty, measured_y_rad=empty, terms=empty, term_count=0, term_layout='',
        parameters=empty, parameter_count=0, parameter_layout='', covariance_diagonal=empty,
        variance_count=0, covariance_trace=empty, prediction_error_x_rad=empty,
        prediction_error_y_rad=empty, rejected_kinds=[],
        rejected_counts=np.zeros(0, dtype=np.uint64))
    command_fields = store.types[COMMAND].__dataclass_fields__
    command = {name: value for name, value in command.items() if name in command_fields}
    reference = store.types[REFERENCE](
        **{name: value for name, value in dict(
            header=header, run_token=7, start_step=0, step_period_s=1e-4,
            theta_x_rad=theta, theta_y_rad=-theta).items()
           if name in store.types[REFERENCE].__dataclass_fields__})
    with BagWriter(path, definitions=definitions) as bag:
        bag.add_metadata(EXPERIMENT_RECORD, {'seed': '1', 'run_token': '7'})
        for topic, type_name, message in (
                ('/pos/plant/samples', PLANT, store.types[PLANT](**plant)),
                ('/pos/controller/samples', COMMAND, store.types[COMMAND](**command)),
                ('/pos/reference', REFERENCE, reference)):
            connection = bag.add_connection(topic, type_name, QOS)
            bag.write(connection, 1000, bytes(store.serialize_cdr(message, type_name)), 900)
    return path


def test_if_a_recording_predates_the_deadline_fields_then_it_reads_without_a_deadline(
        tmp_path):
    bag = _write(tmp_path / 'old', old=True)
    signals = read_signals(bag)
    np.testing.assert_array_equal(signals.truth['theta'][:, 0], 1e-6 * np.arange(STEPS))
    assert len(signals.deadline) == 0
    summary = summarize(load_run(bag), (0.0, STEPS * 1e-4))
    assert summary.deadline is None and summary.paced_wall_s is None
    assert 'deadline' not in summary.as_dict() and 'paced_wall_s' not in summary.as_dict()
    assert 'deadline' not in format_summary(summary)


def test_if_a_real_time_run_is_recorded_then_its_deadline_statistics_are_summarized(tmp_path):
    """Lateness 0, 10, …, 190 µs and steps 5-7, 12 missed: p50 95 µs (linear between the
    10th and 11th order statistics), max 190 µs, 4 missed, longest run 3."""
    lateness = 10_000 * np.arange(STEPS)
    missed = np.zeros(STEPS, dtype=bool)
    missed[[5, 6, 7, 12]] = True
    bag = _write(tmp_path / 'new', old=False, lateness=lateness, missed=missed)
    signals = read_signals(bag)
    np.testing.assert_array_equal(signals.deadline['lateness_ns'][:, 0], lateness)
    deadline = summarize(load_run(bag), (0.0, STEPS * 1e-4)).deadline
    assert deadline.steps == STEPS and deadline.missed == 4
    assert deadline.longest_missed_run == 3
    assert deadline.p50_late_us == 95.0 and deadline.max_late_us == 190.0
    assert deadline.p99_late_us == 0.99 * 190.0
