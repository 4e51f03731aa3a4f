"""Plant node: owns simulated time and steps the stage in lockstep with the controller.

Publishes ``/pos/measurement`` (TiltMeasurement), ``/pos/truth`` (PlantTruth) and ``/clock``
for step k; applies the ``/pos/command`` (DriveCommand) answering step k over
[k·Ts, (k+1)·Ts) and publishes step k+1. Starts on the orchestrator's start signal, which
gives the run length, Ts and the seed. Parameters: :mod:`pos_plant_sim.parameters`.
"""

from pos_common.lockstep import ExperimentMember
from pos_common.node_main import run_node
from pos_common.params import declare_parameters
from pos_common.publishing import PublisherSet
from pos_common.sim_time import stamp_from_ns, step_time_ns
from pos_common.topics import CLOCK, COMMAND, EVENTS, MEASUREMENT, TOPICS, TRUTH
from pos_plant_sim.parameters import NODE_NAME, PARAMETERS
from pos_plant_sim.plant import StagePlant, plant_config
from pos_plant_sim.sensor import SENSOR_LAYOUT
from pos_pointing_msgs.msg import DriveCommand, Event, PlantTruth, TiltMeasurement
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

__all__ = ['PlantNode', 'main']

class PlantNode(Node):
    """The stage simulator node (see module docstring)."""

    def __init__(self):
        super().__init__(NODE_NAME)
        self.values = declare_parameters(self, PARAMETERS)
        v = self.values
        # Build once now so a bad combination fails before the run starts (the model is
        # rebuilt on the start signal with the run's Ts and seed).
        StagePlant(plant_config(v, 1e-4, 0))
        self.plant = None
        self.total_steps = 0
        self.outputs = PublisherSet(self)
        self.measurement_pub = self.outputs.add(MEASUREMENT, TiltMeasurement)
        self.truth_pub = self.outputs.add(TRUTH, PlantTruth)
        self.clock_pub = self.outputs.add(CLOCK, Clock)
        self.event_pub = self.outputs.add(EVENTS, Event)
        self._was_loaded = None
        self.create_subscription(DriveCommand, COMMAND, self._on_command, TOPICS[COMMAND].qos)
        self.member = ExperimentMember(self, self.outputs, self._on_start,
                                       start_timeout_s=v['start_timeout_s'])

    def _on_start(self, signal) -> None:
        self.plant = StagePlant(plant_config(self.values, signal.step_period_s, signal.seed))
        self.total_steps = signal.total_steps
        self.get_logger().info(
            f'running {self.total_steps} steps at Ts = {signal.step_period_s:g} s, '
            f'seed {signal.seed}')
        self._publish_outputs()

    def _on_command(self, command: DriveCommand) -> None:
        if self.plant is None or not self.member.running:
            return
        expected = self.plant.step_index
        if command.step != expected:
            self.member.fail(f'command for step {command.step} while at step {expected}')
        self.plant.advance((command.u_x_v, command.u_y_v))
        self.member.step = self.plant.step_index
        if self.plant.step_index >= self.total_steps:
            self.member.finish()
            return
        self._publish_outputs()
        if self.plant.step_index % self.values['progress_every_steps'] == 0:
            self.member.publish_state(self.member.state)

    def _publish_outputs(self) -> None:
        out = self.plant.outputs()
        stamp_ns = step_time_ns(out.step, self.plant.config.sample_period_s)

        clock = Clock()
        stamp_from_ns(clock.clock, stamp_ns)
        self.clock_pub.publish(clock)

        truth = PlantTruth()
        stamp_from_ns(truth.header.stamp, stamp_ns)
        truth.step = out.step
        truth.theta_x_rad, truth.theta_y_rad = (float(x) for x in out.theta_rad)
        truth.omega_x_rad_s, truth.omega_y_rad_s = (float(x) for x in out.omega_rad_s)
        truth.u_applied_x_v, truth.u_applied_y_v = (float(x) for x in out.u_applied_v)
        truth.stack_voltage_v = out.stack_voltage_v.tolist()
        truth.hysteresis_state = self.plant.drive.hysteresis_state.tolist()
        truth.hysteresis_layout = self.plant.drive.hysteresis_layout
        truth.antenna_loaded = out.antenna_loaded
        if self._was_loaded is not None and out.antenna_loaded != self._was_loaded:
            self._publish_event(truth.header.stamp, out.step, 'antenna_load_switch',
                                f'antenna mounted at step {out.step}: tilt modes now at '
                                f'{self.plant.config.antenna.loaded_frequency_hz:g} Hz')
        self._was_loaded = out.antenna_loaded
        truth.disturbance_x_rad, truth.disturbance_y_rad = (float(x)
                                                            for x in out.disturbance_rad)
        self.truth_pub.publish(truth)

        measurement = TiltMeasurement()
        measurement.header.stamp = truth.header.stamp
        measurement.step = out.step
        measurement.theta_x_rad, measurement.theta_y_rad = (
            float(x) for x in out.measured_rad)
        measurement.sensor_displacement_m = out.sensor_readings_m.tolist()
        measurement.sensor_layout = SENSOR_LAYOUT
        self.measurement_pub.publish(measurement)


    def _publish_event(self, stamp, step: int, code: str, text: str) -> None:
        event = Event()
        event.header.stamp = stamp
        event.step = step
        event.source = self.get_fully_qualified_name()
        event.severity = Event.SEVERITY_INFO
        event.code = code
        event.text = text
        self.event_pub.publish(event)
        self.get_logger().info(text)


def main(args=None):
    return run_node(PlantNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
