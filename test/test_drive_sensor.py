"""Drive chain (push-pull stacks) and differential sensors, against hand computations."""

import numpy as np
import pytest

from pos_plant_sim.drive import DriveChain, DriveConfig
from pos_plant_sim.errors import StageConfigError
from pos_plant_sim.sensor import DifferentialSensors, SensorConfig


def test_if_u_is_applied_then_stacks_are_bias_plus_minus_ten_u():
    chain = DriveChain(DriveConfig())
    u_eff = chain.apply(np.array([1.5, -2.0]))
    np.testing.assert_allclose(chain.stack_voltage_v, [75.0, 45.0, 40.0, 80.0])
    np.testing.assert_allclose(u_eff, [1.5, -2.0])


def test_if_a_stack_limit_is_hit_then_the_effective_input_shrinks():
    chain = DriveChain(DriveConfig(bias_voltage_v=100.0))
    u_eff = chain.apply(np.array([4.0, 0.0]))  # 140 V -> 120 V, 60 V: (120-60)/20 = 3 V
    np.testing.assert_allclose(chain.stack_voltage_v[:2], [120.0, 60.0])
    assert u_eff[0] == pytest.approx(3.0)


def test_if_the_plate_tilts_then_sensors_read_the_differential_and_recover_the_tilt():
    sensors = DifferentialSensors(SensorConfig(baseline_m=0.02, standoff_m=0.001))
    theta = np.array([500e-6, -250e-6])
    readings, measured = sensors.read(theta)
    half = 0.01 * np.sin(theta)
    np.testing.assert_allclose(readings, [0.001 + half[0], 0.001 - half[0],
                                          0.001 + half[1], 0.001 - half[1]], rtol=1e-15)
    np.testing.assert_allclose(measured, theta, rtol=1e-12)


@pytest.mark.parametrize('make, match', [
    (lambda: SensorConfig(baseline_m=-0.01),
     r"'sensor_baseline_m' = -0.01: allowed a double in \[0.0001, 1\]"),
    (lambda: DriveConfig(amplifier_bandwidth_hz=-1.0),
     r"'amplifier_bandwidth_hz' = -1.0: allowed a double in \[0, 1e\+06\]"),
    (lambda: SensorConfig(delay_steps=-1), r"'sensor_delay_steps' = -1: allowed an integer"),
    (lambda: DriveConfig(bias_voltage_v=150.0), r'bias_voltage_v = 150.0: must be in \[0, '
                                                r'stack_voltage_max_v = 120\] V'),
])
def test_if_a_setting_is_invalid_then_one_clear_error_names_it(make, match):
    with pytest.raises(StageConfigError, match=match):
        make()
