"""Drive chain (push-pull stacks) and differential sensors, against hand computations."""

import numpy as np
import pytest

from pos_plant_sim.drive import DriveConfig
from pos_plant_sim.errors import StageConfigError
from pos_plant_sim.kernels import plant_observe
from pos_plant_sim.plant import PlantConfig, SensorConfig, StagePlant


def _applied(drive, u_v):
    """(stack voltages [V], u_eff [V]) after one step of ``u_v`` on a stage with ``drive``."""
    plant = StagePlant(PlantConfig(drive=drive))
    plant.advance(u_v)
    out = plant.outputs()
    return out.stack_voltage_v, out.u_effective_v


def test_if_u_is_applied_then_stacks_are_bias_plus_minus_ten_u():
    stacks, u_eff = _applied(DriveConfig(), (1.5, -2.0))
    np.testing.assert_allclose(stacks, [75.0, 45.0, 40.0, 80.0])
    np.testing.assert_allclose(u_eff, [1.5, -2.0])


def test_if_a_stack_limit_is_hit_then_the_effective_input_shrinks():
    # 140 V -> 120 V, 60 V: (120 - 60) / 20 = 3 V
    stacks, u_eff = _applied(DriveConfig(bias_voltage_v=100.0), (4.0, 0.0))
    np.testing.assert_allclose(stacks[:2], [120.0, 60.0])
    assert u_eff[0] == pytest.approx(3.0)


def test_if_the_plate_tilts_then_sensors_read_the_differential_and_recover_the_tilt():
    plant = StagePlant(PlantConfig(sensor=SensorConfig(baseline_m=0.02, standoff_m=0.001)))
    theta = np.array([500e-6, -250e-6])
    # A state of the stage whose tilt is theta, then the sensors' view of it.
    plant.state.x[:] = np.linalg.lstsq(plant.state.c[0], theta, rcond=None)[0]
    plant_observe(plant.state)
    readings, measured = plant.outputs().sensor_readings_m, plant.outputs().measured_rad
    np.testing.assert_allclose(plant.outputs().theta_rad, theta, rtol=1e-12)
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
