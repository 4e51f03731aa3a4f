"""Parameter checks give one line naming the parameter, the value and what is allowed."""

import pytest

from pos_common.errors import ConfigError
from pos_common.params import ParamSpec, check_value


@pytest.mark.parametrize('value, match', [
    (-1.0, r"parameter 'u_limit_v' = -1.0: allowed a double in \[0.1, 10\]"),
    ('abc', r"parameter 'u_limit_v' = 'abc' \(str\): expected a double in \[0.1, 10\]"),
    (3, r"parameter 'u_limit_v' = 3 \(int\): expected a double .*decimal point"),
    (float('nan'), r"parameter 'u_limit_v' = nan"),
])
def test_if_a_number_is_bad_then_the_error_names_parameter_value_and_range(value, match):
    spec = ParamSpec('u_limit_v', 5.0, 'limit [V]', 0.1, 10.0)
    with pytest.raises(ConfigError, match=match):
        check_value(spec, value)


def test_if_a_choice_is_unknown_then_the_allowed_ones_are_listed():
    spec = ParamSpec('hysteresis_model', 'none', 'model', choices=('none', 'bouc_wen'))
    with pytest.raises(ConfigError, match="allowed one of 'none', 'bouc_wen'"):
        check_value(spec, 'preisach')
    check_value(spec, 'bouc_wen')
