"""The ROS-free loop's step convention, by hand: u(k) aims at r((k+1) Ts) (ROS-free)."""

from dataclasses import replace

import numpy as np
import pytest

from harness import ROOT
from pos_common.errors import ConfigError
from pos_controller.open_loop import OpenLoop
from pos_simulation.experiment import load_experiment
from pos_simulation.simulation import simulate, simulate_experiment
from pos_plant_sim.plant import plant_config_from_file
from pos_trajectory.shapes import Shape

TS = 1e-4


class Ramp(Shape):
    """r(t) = rate · t on x, −rate · t on y [rad]."""

    def __init__(self, rate_rad_per_s: float):
        self.rate = rate_rad_per_s

    def sample(self, t_s):
        t_s = np.asarray(t_s, dtype=float)
        return self.rate * t_s, -self.rate * t_s

    def peak_rad(self):
        return (float('inf'), float('inf'))


@pytest.mark.parametrize('compiled', [True, False], ids=['compiled', 'reference'])
def test_if_an_open_loop_follows_a_ramp_then_u_of_k_is_k_times_r_one_step_ahead(compiled):
    """Open loop u(k) = K r((k+1) Ts), so on a ramp u(k) = K rate (k+1) Ts: a one-sample slip
    of the convention moves every u by K rate Ts (here 1 mV, 0.1 % of u at the end)."""
    gains = (1.0 / 240.6e-6, 1.0 / 235.0e-6)
    plant = plant_config_from_file(ROOT / 'config' / 'plant.yaml', TS, seed=2)
    data = simulate(plant, OpenLoop(gains), Ramp(0.1e-3), 0.1, compiled=compiled)
    k = np.arange(1000)
    expected = np.column_stack([gains[0] * 0.1e-3 * (k + 1) * TS,
                                -gains[1] * 0.1e-3 * (k + 1) * TS])
    np.testing.assert_allclose(data.u_v, expected, rtol=1e-12, atol=0)
    # The record's reference is r(k Ts), the instant the truth is measured at.
    np.testing.assert_allclose(data.reference_rad[:, 0], 0.1e-3 * k * TS, rtol=1e-12, atol=0)


def test_if_an_experiment_lacks_a_node_the_loop_needs_then_one_clear_error_names_it(tmp_path):
    config = load_experiment(ROOT / 'config/experiments/circle_pid.yaml',
                             {'output_dir': str(tmp_path)})
    nodes = {role: spec for role, spec in config.nodes.items() if role != 'trajectory'}
    with pytest.raises(ConfigError, match="experiment 'circle_pid': needs a 'trajectory' node"):
        simulate_experiment(replace(config, nodes=nodes))
