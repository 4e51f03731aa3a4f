"""Plant node: owns simulated time and steps the stage in lockstep with the controller.

Publishes ``/pos/measurement`` (TiltMeasurement), ``/pos/truth`` (PlantTruth) and ``/clock``
for step k; applies the ``/pos/command`` (DriveCommand) answering step k over
[k·Ts, (k+1)·Ts) and publishes step k+1. Starts on the orchestrator's start signal, which
gives the run length and Ts. Parameters: see ``PARAMETERS``.
"""

from pos_common.lockstep import ExperimentMember, stamp_from_ns
from pos_common.node_main import run_node
from pos_common.params import ParamSpec, declare_parameters
from pos_common.publishing import PublisherSet
from pos_common.topics import CLOCK, COMMAND, MEASUREMENT, TOPICS, TRUTH
from pos_plant_sim.drive import HYSTERESIS_MODELS, DriveConfig
from pos_plant_sim.plant import PlantConfig, StagePlant
from pos_plant_sim.sensor import SENSOR_LAYOUT, SensorConfig
from pos_pointing_msgs.msg import DriveCommand, PlantTruth, TiltMeasurement
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

__all__ = ['PlantNode', 'main', 'PARAMETERS']

PARAMETERS = (
    ParamSpec('u_limit_v', 5.0, 'Control-signal saturation per axis [V]', 0.1, 10.0),
    ParamSpec('amplifier_gain', 10.0, 'High-voltage amplifier gain [V/V]', 0.1, 100.0),
    ParamSpec('bias_voltage_v', 60.0, 'PZT stack bias voltage [V]', 0.0, 1000.0),
    ParamSpec('stack_voltage_max_v', 120.0, 'PZT stack voltage upper limit [V]', 1.0, 1000.0),
    ParamSpec('hysteresis_model', 'none', 'PZT stack hysteresis model',
              choices=HYSTERESIS_MODELS),
    ParamSpec('sensor_baseline_m', 0.03,
              'Distance between the two laser sensors of an axis [m]', 1e-4, 1.0),
    ParamSpec('sensor_standoff_m', 0.002, 'Nominal sensor-to-plate gap [m]', 1e-5, 0.1),
    ParamSpec('progress_every_steps', 1000,
              'Publish a RUNNING status every this many steps [steps]', 1, 10_000_000),
    ParamSpec('start_timeout_s', 30.0,
              'Wall time allowed for the start handshake [s]', 0.1, 3600.0),
)


class PlantNode(Node):
    """The stage simulator node (see module docstring)."""

    def __init__(self):
        super().__init__('plant')
        self.values = declare_parameters(self, PARAMETERS)
        v = self.values
        self._drive = DriveConfig(u_limit_v=v['u_limit_v'], amplifier_gain=v['amplifier_gain'],
                                  bias_voltage_v=v['bias_voltage_v'],
                                  stack_voltage_max_v=v['stack_voltage_max_v'],
                                  hysteresis=v['hysteresis_model'])
        self._sensor = SensorConfig(baseline_m=v['sensor_baseline_m'],
                                    standoff_m=v['sensor_standoff_m'])
        self.plant = None
        self.total_steps = 0
        self.outputs = PublisherSet(self)
        self.measurement_pub = self.outputs.add(MEASUREMENT, TiltMeasurement)
        self.truth_pub = self.outputs.add(TRUTH, PlantTruth)
        self.clock_pub = self.outputs.add(CLOCK, Clock)
        self.create_subscription(DriveCommand, COMMAND, self._on_command, TOPICS[COMMAND].qos)
        self.member = ExperimentMember(self, self.outputs, self._on_start,
                                       start_timeout_s=v['start_timeout_s'])

    def _on_start(self, signal) -> None:
        self.plant = StagePlant(PlantConfig(sample_period_s=signal.step_period_s,
                                            drive=self._drive, sensor=self._sensor))
        self.total_steps = signal.total_steps
        self.get_logger().info(
            f'running {self.total_steps} steps at Ts = {signal.step_period_s:g} s')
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
        stamp_ns = round(out.step * self.plant.config.sample_period_s * 1e9)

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
        self.truth_pub.publish(truth)

        measurement = TiltMeasurement()
        measurement.header.stamp = truth.header.stamp
        measurement.step = out.step
        measurement.theta_x_rad, measurement.theta_y_rad = (
            float(x) for x in out.measured_rad)
        measurement.sensor_displacement_m = out.sensor_readings_m.tolist()
        measurement.sensor_layout = SENSOR_LAYOUT
        self.measurement_pub.publish(measurement)


def main(args=None):
    return run_node(PlantNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
