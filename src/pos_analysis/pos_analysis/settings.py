"""Which metrics an experiment reports, and their settings (ROS-free).

An experiment file may list metrics under ``metrics:``, each with optional settings::

    metrics:
      tracking: {}                                  # max / RMS error over report_window_s
      step_response: {tolerance: 0.03, on_target_tolerance_urad: 2.0}
      staircase: {}
      hysteresis_loop: {}
      frequency_response: {band_hz: [10.0, 1000.0], exclude_hz: [650.0, 770.0]}

Without ``metrics:`` the tracking metric alone is reported. Unknown metric names and
settings are errors that name what is allowed.
"""

import copy
import math
from typing import Any, Dict

from pos_analysis.errors import AnalysisConfigError
from pos_common.param_spec import real_number, shown

__all__ = ['METRICS', 'metric_settings']

METRICS: Dict[str, Dict[str, Any]] = {
    'tracking': {},
    'step_response': {'tolerance': 0.03, 'min_step_urad': 1.0,
                      'on_target_tolerance_urad': 2.0, 'on_target_dwell_s': 0.005},
    'staircase': {'min_step_urad': 0.1},
    'hysteresis_loop': {},
    'frequency_response': {'band_hz': [10.0, 1000.0], 'exclude_hz': [650.0, 770.0]},
}
"""Metric names and their default settings (units in the setting names)."""


def _check_setting(metric: str, key: str, value, default, where: str):
    if isinstance(default, list):
        numbers = ([real_number(v) for v in value]
                   if isinstance(value, list) and len(value) == len(default) else [None])
        ok = (None not in numbers and not any(math.isnan(n) for n in numbers)
              and numbers == sorted(numbers) and numbers[0] >= 0)
        allowed = '[low, high] with 0 <= low <= high'
    else:
        numbers = real_number(value)
        ok = numbers is not None and numbers > 0        # NaN is not
        allowed = 'a number > 0'
    if not ok:
        raise AnalysisConfigError(f'{where}: metrics.{metric}.{key} = {shown(value)}: '
                                  f'expected {allowed}')
    return numbers


def metric_settings(section, where: str) -> Dict[str, Dict[str, Any]]:
    """Validated metric selection with defaults filled in (``None``: tracking only)."""
    if section is None:
        return {'tracking': {}}
    if not isinstance(section, dict):
        raise AnalysisConfigError(f"{where}: 'metrics' must map metric names to settings")
    result = {}
    for name, settings in section.items():
        if name not in METRICS:
            raise AnalysisConfigError(f"{where}: unknown metric '{name}'; allowed: "
                                        + ', '.join(METRICS))
        settings = settings or {}
        if not isinstance(settings, dict):
            raise AnalysisConfigError(f'{where}: metrics.{name}: expected a mapping')
        merged = copy.deepcopy(METRICS[name])
        for key, value in settings.items():
            if key not in METRICS[name]:
                raise AnalysisConfigError(
                    f"{where}: metrics.{name}: unknown setting '{key}'; allowed: "
                    + (', '.join(METRICS[name]) or 'none'))
            merged[key] = _check_setting(name, key, value, METRICS[name][key], where)
        result[name] = merged
    return result
