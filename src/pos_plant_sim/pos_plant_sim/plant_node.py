"""Plant node: owns simulated time and steps the stage in lockstep with the controller.

Per step k it publishes ``/pos/measurement`` (TiltMeasurement) — the one message of the
critical path, sent pre-serialized (:mod:`pos_common.lockstep_codec`) — and applies the
``/pos/command`` (DriveCommand, read raw) answering step k over [k·Ts, (k+1)·Ts) before
publishing step k+1. For the recording it keeps every step's true state and measurement
and publishes them in blocks of ``chunk_steps`` steps on ``/pos/plant/samples``
(PlantSamples); ``/clock`` goes out every ``clock_every_steps`` steps (for tools using sim
time; lockstep never waits on it). Starts on the orchestrator's start signal (run token,
run length, Ts, seed). Parameters: :mod:`pos_plant_sim.parameters`.
"""

import time

from pos_common.events import EventReporter, Rejections
from pos_common.lockstep import ExperimentMember
from pos_common.lockstep_codec import decode_command, encode_measurement
from pos_common.node_main import run_node
from pos_common.params import NODE_OPTIONS, declare_parameters
from pos_common.publishing import PublisherSet
from pos_common.sample_messages import plant_samples_message
from pos_common.samples import SampleBlock
from pos_common.sim_time import NS_PER_S, stamp_from_ns, step_time_ns
from pos_common.topics import CLOCK, COMMAND, MEASUREMENT, PLANT_SAMPLES, subscribe
from pos_plant_sim.parameters import NODE_NAME, PARAMETERS
from pos_pointing_msgs.msg import DriveCommand, PlantSamples, TiltMeasurement
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

__all__ = ['PlantNode', 'main', 'RESEND_AFTER_S']

RESEND_AFTER_S = 0.5
"""Wall time after which an unanswered measurement is sent again [s]."""



class PlantNode(Node):
    """The stage simulator node (see module docstring)."""

    def __init__(self):
        super().__init__(NODE_NAME, **NODE_OPTIONS)
        self.values = declare_parameters(self, PARAMETERS)
        v = self.values
        # The stage's modules load numba and scipy (about a second of a node's start, more
        # on a loaded machine): imported once the parameters have passed their checks, so
        # that a bad value fails without that wait.
        from pos_plant_sim import kernels, plant
        self.stage = plant
        self.recorded_outputs = kernels.RECORDED_OUTPUTS
        # Build once now so a bad combination fails before the run starts (the model is
        # rebuilt on the start signal with the run's Ts and seed).
        plant.StagePlant(plant.plant_config(v, 1e-4, 0))
        self.plant, self.samples, self.total_steps = None, None, 0
        self.outputs = PublisherSet(self)
        self.measurement_pub = self.outputs.add(MEASUREMENT, TiltMeasurement)
        self.samples_pub = self.outputs.add(PLANT_SAMPLES, PlantSamples)
        self.clock_pub = self.outputs.add(CLOCK, Clock) if v['publish_clock'] else None
        self.events = EventReporter(self, self.outputs)
        self.rejections = Rejections(self.events)
        self.run_token = 0
        self.clock_message = Clock()
        self._was_loaded = None
        subscribe(self, COMMAND, DriveCommand, self._on_command, raw=True)
        self.member = ExperimentMember(self, self.outputs, self._on_start,
                                       start_timeout_s=v['start_timeout_s'])
        # The measurement waiting for its command, re-sent if no command comes: a reader
        # matched a moment after the start (or a measurement lost) must not stall the run;
        # the controller answers a repeat once (its step check) and repeats its answer.
        self._waiting = None               # (bytes, wall time sent)
        self.create_timer(RESEND_AFTER_S / 2, self._resend)

    def _on_start(self, signal) -> None:
        self.plant = self.stage.StagePlant(self.stage.plant_config(
            self.values, signal.step_period_s, signal.seed))
        self.total_steps = signal.total_steps
        self.run_token = self.events.run_token = signal.run_token
        self.events.step_period_s = signal.step_period_s
        self.samples = SampleBlock(
            self.recorded_outputs + (('hysteresis', len(self.plant.state.hysteresis)),),
            self.values['chunk_steps'])
        self.get_logger().info(
            f'running {self.total_steps} steps at Ts = {signal.step_period_s:g} s, '
            f'seed {signal.seed}')
        self._step_outputs()

    def _on_command(self, data: bytes) -> None:
        if self.plant is None or not self.member.running:
            return
        expected = self.plant.step_index
        command = decode_command(data)
        # Strays (another run, a replayed bag, a mistyped ros2 topic pub) are refused before
        # they touch the stage: the run's token and exactly the step the stage is at.
        if command is None:
            self.rejections.reject(expected, 'malformed', 'a /pos/command message that is '
                                   'not a DriveCommand')
            return
        if command.run_token != self.run_token:
            self.rejections.reject(expected, 'token', f'a command with run token '
                                   f'{command.run_token} (this run: {self.run_token})')
            return
        if command.step == expected - 1:
            return      # the controller's repeat of an answer already applied (see _resend)
        if command.step != expected:
            self.rejections.reject(expected, 'step', f'a command for step {command.step} '
                                   f'while at step {expected}')
            return
        rejected = self.plant.rejected_inputs
        self._waiting = None
        self.plant.advance((command.u_x_v, command.u_y_v))
        if self.plant.rejected_inputs != rejected:
            self.rejections.reject(expected, 'non_finite', f'the command for step {expected} '
                                   f'has u = ({command.u_x_v!r}, {command.u_y_v!r}) V: the '
                                   'last valid input is applied instead')
        self.member.step = self.plant.step_index
        if self.plant.step_index >= self.total_steps:
            self._publish_samples()
            self.rejections.report_totals(self.plant.step_index)
            self.member.finish()
            return
        self._step_outputs()
        if self.plant.step_index % self.values['progress_every_steps'] == 0:
            self.member.publish_state(self.member.state)

    def _step_outputs(self) -> None:
        """Publish step k's measurement, then record step k (and publish the clock, and a
        full block): the controller waits for the measurement alone, so the bookkeeping
        runs while it computes."""
        out = self.plant.outputs()
        step = out.step
        stamp_ns = step_time_ns(step, self.plant.config.sample_period_s)
        sec, nanosec = divmod(stamp_ns, NS_PER_S)
        data = encode_measurement(sec, nanosec, self.run_token, step,
                                  float(out.measured_rad[0]), float(out.measured_rad[1]))
        self.measurement_pub.publish(data)
        self._waiting = (data, time.monotonic())
        row, columns, record = self.samples.row(step), self.samples.slices, self.plant.state.out[0]
        for name, _ in self.recorded_outputs:
            row[columns[name]] = record[name]
        row[columns['hysteresis']] = self.plant.state.hysteresis
        if self._was_loaded is not None and out.antenna_loaded != self._was_loaded:
            self.events.report(step, 'antenna_load_switch', self.stage.load_switch_text(
                step, self.plant.config.antenna.loaded_frequency_hz))
        self._was_loaded = out.antenna_loaded
        if self.samples.full:
            self._publish_samples()
        if self.clock_pub is not None and step % self.values['clock_every_steps'] == 0:
            stamp_from_ns(self.clock_message.clock, stamp_ns)
            self.clock_pub.publish(self.clock_message)

    def _resend(self) -> None:
        if self._waiting is None or not self.member.running:
            return
        data, sent = self._waiting
        if time.monotonic() - sent > RESEND_AFTER_S:
            self.measurement_pub.publish(data)
            self._waiting = (data, time.monotonic())

    def _publish_samples(self) -> None:
        block = self.samples
        if block.count == 0:
            return
        message = plant_samples_message(block.values[:block.count], block.slices,
                                        block.start_step, self.plant.config.sample_period_s,
                                        self.run_token, self.plant.hysteresis_layout,
                                        self.stage.SENSOR_LAYOUT)
        self.rejections.fill(message)
        self.samples_pub.publish(message)
        block.clear()


def main(args=None):
    return run_node(PlantNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
