"""Property-based tests (hypothesis; seeded under make test, exploring under make soak:
harness.fuzzed): no input whatsoever gets through the stage's protection.

For any sequence of commands — NaN, ±inf, ±1e300, denormals, alternating extremes, ordinary
values — and each hysteresis model, the plant:

- never applies more than the ±5 V limit (the amplifier's swing / gain),
- never drives a stack outside 0–120 V,
- keeps every state, tilt and measurement finite,
- and agrees with the numpy oracle (test/oracles/plant.py) step by step.
"""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from harness import ROOT, fuzzed
from oracles import plant as oracle
from pos_plant_sim.plant import StagePlant, plant_config_from_file

HOSTILE = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, 5e-324, -5e-324, 0.0,
                     -0.0, 5.0, -5.0, 1e9, -1e9]),
    st.floats(-10.0, 10.0))
COMMANDS = st.lists(st.tuples(HOSTILE, HOSTILE), min_size=1, max_size=60)

_CONFIGS = {}


def _config(model: str):
    if model not in _CONFIGS:
        _CONFIGS[model] = plant_config_from_file(
            ROOT / 'config/plant.yaml', 1e-4, seed=5,
            overrides={'hysteresis_model': model, 'amplifier_bandwidth_hz': 3000.0,
                       'amplifier_slew_rate_v_per_s': 2e5, 'creep_per_decade': 0.02})
    return _CONFIGS[model]


def _check(outputs, limit_v: float, v_max: float) -> None:
    assert np.all(np.abs(outputs.u_applied_v) <= limit_v + 1e-12)
    assert np.all(outputs.stack_voltage_v >= 0.0) and np.all(outputs.stack_voltage_v <= v_max)
    for field in ('theta_rad', 'omega_rad_s', 'measured_rad', 'sensor_readings_m'):
        assert np.all(np.isfinite(getattr(outputs, field))), field


@pytest.mark.parametrize('model', ['bouc_wen', 'prandtl_ishlinskii', 'none'])
@fuzzed(40)
@given(commands=COMMANDS)
def test_if_any_commands_arrive_then_the_stage_stays_within_its_limits_and_finite(model,
                                                                                 commands):
    config = _config(model)
    plant = StagePlant(config, noise_rows=64)
    limit, v_max = config.drive.u_limit_v, config.drive.stack_voltage_max_v
    for command in commands:
        before = {name: np.array(value) for name, value in plant.state._asdict().items()}
        plant.advance(command)
        actual, expected = plant.outputs(), oracle.step(before, command)
        _check(actual, limit, v_max)
        assert np.all(np.isfinite(plant.state.x)) and np.all(np.isfinite(plant.state.lags))
        for field, name in (('theta_rad', 'theta'), ('measured_rad', 'measured'),
                            ('stack_voltage_v', 'stack_voltage'), ('u_applied_v', 'u_applied')):
            value = getattr(actual, field)
            assert np.allclose(value, expected[name], rtol=0,
                               atol=1e-9 * np.max(np.abs(value))), field
    rejected = sum(not (math.isfinite(u) and math.isfinite(v)) for u, v in commands)
    assert plant.rejected_inputs == rejected
