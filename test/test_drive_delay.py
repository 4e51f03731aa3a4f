"""The drive's delay (``drive_delay_s``: whole periods and a fraction of one) against
independent answers.

- The delayed ZOH's input columns (:func:`pos_stage_model.model.path_zoh_delayed`) against
  ``scipy.linalg.expm`` of the augmented matrix [[A, B], [0, 0]], at fractions across the
  period.
- The plant with a drive delay, open loop with random held commands, against
  ``scipy.signal.lsim`` of the continuous Eq. 27 (a grid with every instant the input
  changes, ZOH between them), sampled at the steps: the plant's discrete step is exact for a
  held input, so they agree to rounding (4e-13 of the tilt at most, over 30,000 grid steps).
- At a whole number n of periods, the closed loop (PID, MVSTC; four seeds) with the drive
  delayed by n gives the same commands and measurements as with the sensors delayed by n,
  the truth n steps later, bit for bit, where the noise is drawn the same way (sensor noise
  and vibration off: with them on, the sensor delay shows the noise drawn n steps earlier).
"""

import numpy as np
import pytest
from scipy import linalg, signal

from harness import ROOT
from pos_common.param_spec import params_file_values
from pos_controller.laws import make_control_law
from pos_controller.parameters import PARAMETERS
from pos_plant_sim.plant import StagePlant, plant_config_from_file
from pos_simulation.simulation import simulate
from pos_stage_model.model import EQ27_PATHS_URAD, path_zoh_delayed, split_delay
from pos_stage_model.perturbation import perturbation
from pos_trajectory.shapes import Ellipse

TS = 1e-4
CONFIG = ROOT / 'config'
QUIET = {'sensor_noise_rms_m': 0.0, 'sensor_quantization_m': 0.0, 'hysteresis_model': 'none'}


def _expm_columns(path, delay_s):
    a = np.array([[0.0, 1.0], [-path.a0, -path.a1]])
    augmented = np.zeros((3, 3))
    augmented[:2, :2], augmented[1, 2] = a, path.gain

    def gamma(t):
        return linalg.expm(augmented * t)[:2, 2]
    return gamma(TS - delay_s), linalg.expm(a * (TS - delay_s)) @ gamma(delay_s)


@pytest.mark.parametrize('name', sorted(EQ27_PATHS_URAD))
def test_if_the_input_changes_within_the_step_then_the_columns_are_expms(name):
    path = EQ27_PATHS_URAD[name]
    for fraction in (0.0, 1e-6, 0.1, 0.37, 0.5, 0.93, 1 - 1e-9):
        delay = fraction * TS
        _, now, late = path_zoh_delayed(path, TS, delay)
        expected_now, expected_late = _expm_columns(path, delay)
        scale = np.max(np.abs(expected_now + expected_late))
        np.testing.assert_allclose(now, expected_now, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(late, expected_late, rtol=0, atol=1e-12 * scale)


def test_if_a_delay_is_split_then_whole_periods_are_whole_despite_rounding():
    assert split_delay(3e-4, TS) == (3, 0.0)         # 3e-4 / 1e-4 = 2.9999999999999996
    assert split_delay(0.0, TS) == (0, 0.0)
    periods, fraction = split_delay(2.35e-4, TS)
    assert periods == 2 and fraction == pytest.approx(0.35e-4, abs=1e-18)


@pytest.mark.parametrize('periods, per_period', [(0.37, 100), (1.0, 1), (2.35, 20),
                                                 (0.95, 20)])
def test_if_the_drive_is_delayed_then_the_stage_is_lsim_of_the_delayed_input(periods,
                                                                             per_period):
    """Open loop, u held over each period, the stage's input ``periods`` × Ts late: the
    tilt at every step is the continuous model's (``scipy.signal.lsim``, ZOH on a uniform
    grid of ``per_period`` points a period, on which every change falls)."""
    config = plant_config_from_file(CONFIG / 'plant.yaml', TS, seed=3,
                                    overrides=dict(QUIET, drive_delay_s=periods * TS))
    steps = 300
    u = np.random.default_rng(int(periods * 100)).uniform(-4.0, 4.0, (steps, 2))
    theta = StagePlant(config).simulate(u)
    late = int(round(periods * per_period))          # the delay in grid points
    grid = np.arange(steps * per_period + 1) * (TS / per_period)
    held = np.zeros((len(grid), 2))
    for k in range(steps):
        held[k * per_period + late:] = u[k]
    expected = np.zeros((len(grid), 2))
    for name, path in EQ27_PATHS_URAD.items():
        out, inp = (0 if name[0] == 'x' else 1), (0 if name[1] == 'x' else 1)
        system = signal.lti([path.gain * 1e-6], [1.0, path.a1, path.a0])
        _, y, _ = signal.lsim(system, held[:, inp], grid, interp=False)
        expected[:, out] += y
    error = np.max(np.abs(theta - expected[::per_period][:steps]))
    # Achieved 4e-13 of the tilt at most; with the plant's coefficients moved in their last
    # bits (POS_PERTURB_LAST_BITS = 1e-12, make test-perturbed) 300 steps of the lightly
    # damped mode carry that to 5e-11: the bound is the larger of the two, with room.
    assert error <= max(1e-11, 200 * perturbation()) * np.max(np.abs(theta)), error


def _law(control_law):
    files = [CONFIG / 'controller_pid.yaml']
    if control_law == 'mvstc':
        files.append(CONFIG / 'controller_mvstc.yaml')
    return make_control_law(params_file_values(files, 'controller', PARAMETERS, {}), TS)


@pytest.mark.parametrize('control_law', ['pid', 'mvstc'])
@pytest.mark.parametrize('periods', [1, 2])
def test_if_the_drive_is_late_by_whole_periods_then_the_loop_is_the_sensor_delays(
        control_law, periods):
    circle = Ellipse(100e-6, 100e-6, 5.0, 0.0)
    for seed in (1, 2, 3, 4):
        runs = {}
        for which, overrides in (('sensor', {'sensor_delay_steps': periods}),
                                 ('drive', {'drive_delay_s': periods * TS})):
            config = plant_config_from_file(CONFIG / 'plant.yaml', TS, seed=seed,
                                            overrides=dict(QUIET, **overrides,
                                                           hysteresis_model='bouc_wen'))
            runs[which] = simulate(config, _law(control_law), circle, 0.2)
        sensor, drive = runs['sensor'], runs['drive']
        assert np.array_equal(drive.u_v, sensor.u_v)
        assert np.array_equal(drive.measured_rad, sensor.measured_rad)
        assert np.array_equal(drive.truth_rad[periods:], sensor.truth_rad[:-periods])
        assert np.all(drive.truth_rad[:periods] == 0.0)
