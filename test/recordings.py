"""Recordings written without running the nodes: the sample blocks a run would record, built
with rosbags' types from the installed message definitions and written with the suite's own
BagWriter, so the readers (read_signals, summarize, identify) can be tested on known data."""

from typing import Mapping, Optional

import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from pos_recording.bag import EXPERIMENT_RECORD, qos_to_yaml
from pos_recording.bag_writer import BagWriter
from pos_recording.msgdefs import MessageDefinitions

__all__ = ['write_recording', 'PLANT', 'COMMAND', 'REFERENCE']

QOS = qos_to_yaml('keep_all', 0, 'reliable', 'volatile')
PLANT = 'pos_pointing_msgs/msg/PlantSamples'
COMMAND = 'pos_pointing_msgs/msg/ControllerSamples'
REFERENCE = 'pos_pointing_msgs/msg/ReferenceChunk'
RUN_TOKEN = 7


class _Definitions(MessageDefinitions):
    """The installed definitions; with ``old``, PlantSamples as it was before the deadline
    fields (True) or before ``io_latency_ns`` ('io_latency')."""

    def __init__(self, old):
        super().__init__()
        self.old = old

    def text(self, type_name: str) -> str:
        text = super().text(type_name)
        if self.old and type_name == PLANT:
            cut = ("# The loop's own I/O latency" if self.old == 'io_latency'
                   else '# Deadlines of a real-time run')
            text = text[:text.index(cut)]
        return text


def _c(array) -> np.ndarray:
    return np.ascontiguousarray(array)


def write_recording(path, theta_rad, measured_rad, u_v, source: int = 0,
                    antenna_loaded=None, lateness_ns=None, missed=None, io_latency_ns=None,
                    old=False,
                    block_steps: int = 1000, sample_period_s: float = 1e-4,
                    experiment: Optional[Mapping[str, str]] = None):
    """A recording at ``path`` of N steps: the true and measured tilt (N, 2) [rad], the drive
    (N, 2) [V] from the law ``source`` (DriveCommand.SOURCE_*), optionally the antenna's
    state (N,) and a real-time run's lateness (N,) [ns], missed flags (N,) and I/O latency
    (N,) [ns] (None: none, as recordings made before it), in plant and
    controller blocks of ``block_steps``, and the reference (= the truth). ``experiment``:
    the record stored with it (seed and run token by default). ``old``: True, PlantSamples
    as it was before the deadline fields; 'io_latency', before ``io_latency_ns``."""
    theta, measured, u = (np.asarray(a, dtype=float) for a in (theta_rad, measured_rad, u_v))
    steps = len(theta)
    loaded = (np.zeros(steps, dtype=bool) if antenna_loaded is None
              else np.asarray(antenna_loaded, dtype=bool))
    definitions = _Definitions(old)
    store = get_typestore(Stores.ROS2_JAZZY)
    for name in (PLANT, COMMAND, REFERENCE):
        store.register(get_types_from_msg(definitions.text(name), name))
    header = store.types['std_msgs/msg/Header'](
        stamp=store.types['builtin_interfaces/msg/Time'](sec=0, nanosec=0), frame_id='')
    record = {'seed': '1', 'run_token': str(RUN_TOKEN), **(experiment or {})}
    with BagWriter(path, definitions=definitions) as bag:
        bag.add_metadata(EXPERIMENT_RECORD, dict(record))
        connections = {topic: bag.add_connection(topic, type_name, QOS) for topic, type_name in (
            ('/pos/plant/samples', PLANT), ('/pos/controller/samples', COMMAND),
            ('/pos/reference', REFERENCE))}
        for start in range(0, steps, block_steps):
            rows = slice(start, min(start + block_steps, steps))
            count = rows.stop - rows.start
            common = dict(header=header, run_token=RUN_TOKEN, start_step=start,
                          step_period_s=sample_period_s)
            zeros, empty = np.zeros(count), np.zeros(0)
            plant = dict(
                common, theta_x_rad=_c(theta[rows, 0]), theta_y_rad=_c(theta[rows, 1]),
                omega_x_rad_s=zeros, omega_y_rad_s=zeros, u_applied_x_v=_c(u[rows, 0]),
                u_applied_y_v=_c(u[rows, 1]), stack_voltage_v=np.full(4 * count, 60.0),
                hysteresis_state=empty, hysteresis_size=0, hysteresis_layout='',
                antenna_loaded=_c(loaded[rows]), disturbance_x_rad=zeros,
                disturbance_y_rad=zeros, measured_x_rad=_c(measured[rows, 0]),
                measured_y_rad=_c(measured[rows, 1]), sensor_displacement_m=np.zeros(4 * count),
                sensor_layout='x_a,x_b,y_a,y_b', rejected_kinds=[],
                rejected_counts=np.zeros(0, dtype=np.uint64))
            if old is not True:        # the fields the definition lacks are left out below
                plant.update(
                    lateness_ns=np.zeros(0, dtype=np.int64) if lateness_ns is None
                    else np.asarray(lateness_ns[rows], dtype=np.int64),
                    missed=np.zeros(0, dtype=bool) if missed is None
                    else np.asarray(missed[rows], dtype=bool),
                    io_latency_ns=np.zeros(0, dtype=np.int64) if io_latency_ns is None
                    else np.asarray(io_latency_ns[rows], dtype=np.int64))
            command = dict(
                common, u_x_v=_c(u[rows, 0]), u_y_v=_c(u[rows, 1]),
                saturated_x=np.zeros(count, dtype=bool), saturated_y=np.zeros(count, dtype=bool),
                source=np.full(count, source, dtype=np.uint8),
                diagnostics_step=np.zeros(0, dtype=np.uint64), health=np.zeros(0, dtype=np.uint8),
                reference_x_rad=empty, reference_y_rad=empty, measured_x_rad=empty,
                measured_y_rad=empty, terms=empty, term_count=0, term_layout='',
                parameters=empty, parameter_count=0, parameter_layout='',
                covariance_diagonal=empty, variance_count=0, covariance_trace=empty,
                prediction_error_x_rad=empty, prediction_error_y_rad=empty, rejected_kinds=[],
                rejected_counts=np.zeros(0, dtype=np.uint64))
            reference = dict(common, theta_x_rad=_c(theta[rows, 0]), theta_y_rad=_c(theta[rows, 1]))
            stamp = 1000 + start
            for topic, type_name, fields in (('/pos/plant/samples', PLANT, plant),
                                             ('/pos/controller/samples', COMMAND, command),
                                             ('/pos/reference', REFERENCE, reference)):
                known = store.types[type_name].__dataclass_fields__
                message = store.types[type_name](
                    **{name: value for name, value in fields.items() if name in known})
                bag.write(connections[topic], stamp,
                          bytes(store.serialize_cdr(message, type_name)), stamp - 100)
    return path
