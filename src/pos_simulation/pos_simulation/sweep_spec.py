"""Sweep specs: a base experiment, what to vary, the seeds and the metrics (ROS-free).

A spec is YAML (``yaml.safe_load``)::

    sweep:
      name: rho_vs_loaded_frequency
      experiment: circle_mvstc_loaded   # config/experiments/<name>.yaml, an installed one or
                                        # a path; a list of them: an axis 'experiment'
      duration_s: 4.0                   # optional: the runs' length (else the file's)
      set:                              # optional: the same overrides in every case
        plant.hysteresis_model: bouc_wen
      grid:                             # every combination, in this order (the last fastest)
        controller.mvstc.rho: [1.0, 3.0, 10.0]
        plant.loaded_frequency_hz: {linspace: [60.0, 120.0, 8]}
        law:                            # a named axis: each label a set of overrides
          shipped: {}
          adapt_everything: {controller.mvstc.model_switching: false}
      random:                           # optional: seeded draws, each combined with the grid
        {count: 10, seed: 1, parameters: {plant.loaded_frequency_hz: {uniform: [60.0, 120.0]}}}
      seeds: {from: 1, to: 20}          # or a list; the innermost axis (default: the file's)
      metrics:                          # what each case reports, over stated windows [s]
        max_error_urad: {of: max_abs_error, window_s: [2.0, 4.0]}
        early_urad: {of: max_abs_error,
                     window_s: [{parameter: plant.antenna_load_at_s, plus: 0.3}, 4.0]}
        rms_x_urad: {of: rms_error, axis: x, window_s: report}   # the file's report window
        settling_ms: {of: settling_time_ms, window_s: [0.0, 0.3]}  # steps starting in it
      batch_size: 8                     # optional: cases per Dask task
      through_nodes: false              # true: each case through the nodes (sweep_nodes);
                                        # {every: N}: cases 0, N, 2N, ... only

A parameter is ``<role>.<name>`` (role ``plant``, ``controller`` or ``trajectory``, the name
as in its params files), every value checked against the node's spec when the spec is read.
Each case carries its full configuration (every parameter of the three nodes), so a worker
needs only the suite installed, and its key (:func:`case_key`) hashes what it runs.
"""

import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np
import yaml

from pos_common.errors import ConfigError
from pos_common.param_spec import check_value, real_number, shown
from pos_controller.parameters import PARAMETERS as LAW_PARAMETERS
from pos_plant_sim.parameters import PARAMETERS as PLANT_PARAMETERS
from pos_simulation.experiment import ExperimentConfig, find_experiment, load_experiment
from pos_stage_model.model_file import sha256_of
from pos_trajectory.parameters import PARAMETERS as SHAPE_PARAMETERS

__all__ = ['SweepSpecError', 'Metric', 'Case', 'SweepSpec', 'load_spec', 'case_key',
           'METRIC_KINDS', 'ROLES', 'RESERVED_COLUMNS']

ROLES = {'plant': PLANT_PARAMETERS, 'controller': LAW_PARAMETERS,
         'trajectory': SHAPE_PARAMETERS}
"""The nodes a case configures, and their parameter tables."""
METRIC_KINDS = ('max_abs_error', 'rms_error', 'settling_time_ms')
"""``of:`` a metric: the largest |e| or the RMS of e = true tilt − reference [µrad], or the
longest settling time of the reference steps starting in the window [ms]
(:func:`pos_simulation.sweep_cases.settling_time_ms`)."""
AXES = ('both', 'x', 'y')
"""``axis:`` of a metric; ``both``: the larger of the two axes' figures."""
RESERVED_COLUMNS = ('case', 'key', 'experiment', 'seed', 'draw', 'through_nodes', 'status',
                    'error',
                    'stopped_at_s', 'events', 'active', 'model_switches', 'fallbacks',
                    'config', 'wall_s')
"""Columns every table has: a named axis or a metric may not take their names."""
_TOP_KEYS = {'name', 'experiment', 'duration_s', 'set', 'grid', 'random', 'seeds', 'metrics',
             'batch_size', 'through_nodes'}


class SweepSpecError(ConfigError):
    """The sweep spec is invalid (one line: the file, the key, the value, what is allowed)."""


@dataclass(frozen=True)
class Metric:
    """One column of figures: ``of`` over ``window_s`` on ``axis``.

    A window bound is a time [s], ``'report'`` (the experiment's report window) or
    ``(parameter, plus)``: a swept parameter's value plus ``plus`` [s].
    """

    name: str
    of: str
    axis: str
    window_s: Tuple[Any, Any]


@dataclass(frozen=True)
class Case:
    """One run: the base experiment, its overrides by role, the seed, and the table's columns
    for it (the axes' values and labels)."""

    index: int
    experiment: str
    overrides: Dict[str, Dict[str, Any]]
    seed: int
    columns: Dict[str, Any]
    windows: Tuple[Tuple[float, float], ...]
    """Each metric's window [s], resolved for this case."""
    through_nodes: bool = False
    """The case runs through the nodes (:mod:`pos_simulation.sweep_nodes`)."""


@dataclass(frozen=True)
class SweepSpec:
    """A validated spec: its cases in order and what they need to run."""

    name: str
    source_path: Path
    source_text: str
    templates: Dict[str, ExperimentConfig]
    """Each base experiment with every node parameter resolved (no params file left)."""
    metrics: Tuple[Metric, ...]
    axes: Tuple[Tuple[str, str], ...]
    """(column, 'number' or 'label') of each swept axis, in the grid's order."""
    cases: Tuple[Case, ...]
    batch_size: Optional[int] = None
    column_types: Dict[str, str] = field(default_factory=dict)
    """The axes' columns: 'float', 'int', 'bool' or 'str' (lists are JSON text)."""
    nodes_every: int = 0
    """Every this many cases one runs through the nodes (cases 0, N, 2N, ...): 1 all of
    them, 0 none (:mod:`pos_simulation.sweep_nodes`)."""
    file_digests: Dict[str, str] = field(default_factory=dict, compare=False, repr=False)
    """SHA-256 of each file a case reads, by path, read once per spec (a sweep keys its
    cases and writes their rows from the same digests)."""

    @property
    def all_through_nodes(self) -> bool:
        """Every case runs through the nodes (no cluster needed)."""
        return all(case.through_nodes for case in self.cases)

    def configuration(self, case: Case) -> Dict[str, Any]:
        """Everything ``case`` runs with, as plain data (its key is a hash of this)."""
        template = self.templates[case.experiment]
        nodes = {role: {**template.nodes[role].parameters, **case.overrides.get(role, {})}
                 for role in ROLES}
        files = {f'{role}.{name}': self._file_digest(value) for role, values in nodes.items()
                 for name, value in values.items() if name.endswith('_file') and value}
        return {'experiment': {'base': case.experiment, 'seed': case.seed,
                               'duration_s': template.duration_s,
                               'sample_period_s': template.sample_period_s,
                               'switchable': template.switchable,
                               **({'through_nodes': True} if case.through_nodes else {})},
                **nodes, **({'file_sha256': files} if files else {}),
                'metrics': [{'name': m.name, 'of': m.of, 'axis': m.axis, 'window_s': list(w)}
                            for m, w in zip(self.metrics, case.windows, strict=True)]}

    def _file_digest(self, path: str) -> str:
        """SHA-256 of a file a case reads (``'unreadable'`` if it cannot be read; the case
        then fails as the node would): a case's key changes with the file's content, not
        only its name."""
        if path not in self.file_digests:
            try:
                self.file_digests[path] = sha256_of([path])
            except OSError:
                self.file_digests[path] = 'unreadable'
        return self.file_digests[path]


def case_key(configuration: Dict[str, Any], machine: Dict[str, str]) -> str:
    """SHA-256 (32 hex digits) of a case's configuration and the machine fingerprint
    (:func:`pos_common.machine.machine_fingerprint`: CPU, library versions, the installed
    suite's sources): a result is reused only for the same case, code and kind of machine."""
    text = json.dumps({'case': configuration, 'machine': machine}, sort_keys=True,
                      allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def _fail(where: str, text: str):
    raise SweepSpecError(f'{where}: {text}')


def _parameter(name: Any, where: str) -> Tuple[str, str]:
    """(role, parameter name) of ``role.name``, or a one-line error."""
    if not isinstance(name, str) or '.' not in name:
        _fail(where, f'{shown(name)}: expected <role>.<parameter> with role one of '
              + ', '.join(ROLES))
    role, parameter = name.split('.', 1)
    if role not in ROLES:
        _fail(where, f'{name!r}: unknown role {role!r}; allowed: ' + ', '.join(ROLES))
    if parameter not in ROLES[role]:
        _fail(where, f'unknown parameter {name!r} (no {parameter!r} in the {role} node\'s '
              'parameters)')
    return role, parameter


def _checked(name: str, value: Any, where: str) -> Tuple[str, str, Any]:
    role, parameter = _parameter(name, where)
    try:
        check_value(ROLES[role][parameter], value)
    except ConfigError as error:
        _fail(f'{where}.{name}', str(error))
    return role, parameter, value


def _values(given: Any, where: str) -> List[Any]:
    """An axis's values: a list, ``{from: a, to: b[, step: s]}`` (integers, inclusive) or
    ``{linspace: [start, stop, count]}``."""
    if isinstance(given, list):
        values = given
    elif isinstance(given, dict) and set(given) <= {'from', 'to', 'step'} and given:
        low, high, step = given.get('from'), given.get('to'), given.get('step', 1)
        if not all(isinstance(v, int) and not isinstance(v, bool) for v in (low, high, step)) \
                or step < 1:
            _fail(where, f'{shown(given)}: expected {{from: <integer>, to: <integer>'
                  '[, step: <integer >= 1>]}')
        values = list(range(low, high + 1, step))
    elif isinstance(given, dict) and set(given) == {'linspace'}:
        spec = given['linspace']
        numbers = [real_number(v) for v in spec] if isinstance(spec, list) else []
        if len(numbers) != 3 or None in numbers or not isinstance(spec[2], int) \
                or isinstance(spec[2], bool) or not all(map(math.isfinite, numbers)):
            _fail(where, f'{shown(given)}: expected {{linspace: [start, stop, count]}}')
        values = [float(v) for v in np.linspace(numbers[0], numbers[1], spec[2])]
    else:
        _fail(where, f'{shown(given)}: expected a list of values, {{from: a, to: b}} or '
              '{linspace: [start, stop, count]}')
    if not values:
        _fail(where, 'no values: an empty grid runs nothing')
    return values


def _overrides(mapping: Any, where: str) -> Dict[str, Dict[str, Any]]:
    if not isinstance(mapping, dict):
        _fail(where, f'{shown(mapping)}: expected a mapping of <role>.<parameter> to values')
    result: Dict[str, Dict[str, Any]] = {}
    for name, value in mapping.items():
        role, parameter, value = _checked(name, value, where)
        result.setdefault(role, {})[parameter] = value
    return result


def _merge(*parts: Dict[str, Dict[str, Any]]) -> Dict[str, Dict[str, Any]]:
    roles = sorted({role for part in parts for role in part})
    return {role: {k: v for part in parts for k, v in part.get(role, {}).items()}
            for role in roles}


def _column(value: Any) -> Any:     # a list parameter's value: a JSON text column
    return json.dumps(value) if isinstance(value, list) else value


def _kind(values: Sequence[Any]) -> str:
    kinds = {type(v) for v in values}
    if kinds == {bool}:
        return 'bool'
    if kinds == {int}:
        return 'int'
    if kinds <= {int, float}:
        return 'float'
    return 'str'


def _metrics(given: Any, where: str) -> Tuple[Metric, ...]:
    if not isinstance(given, dict) or not given:
        _fail(where, 'expected a mapping of metric names to {of: <kind>, window_s: [a, b]}; '
              'kinds: ' + ', '.join(METRIC_KINDS))
    metrics = []
    for name, entry in given.items():
        here = f'{where}.{name}'
        if not isinstance(name, str) or not name.isidentifier() or name in RESERVED_COLUMNS:
            _fail(here, 'a metric name is a word of letters, digits and _ and not one of '
                  + ', '.join(RESERVED_COLUMNS))
        if not isinstance(entry, dict) or not set(entry) <= {'of', 'axis', 'window_s'}:
            _fail(here, f'{shown(entry)}: expected {{of: <kind>, axis: both|x|y, window_s: '
                  '[start, end] or report}')
        of, axis = entry.get('of'), entry.get('axis', 'both')
        if of not in METRIC_KINDS:
            _fail(f'{here}.of', f'unknown metric {shown(of)}; allowed: '
                  + ', '.join(METRIC_KINDS))
        if axis not in AXES:
            _fail(f'{here}.axis', f'{shown(axis)}: allowed ' + ', '.join(AXES))
        window = entry.get('window_s', 'report')
        if window == 'report':
            bounds = ('report', 'report')
        elif isinstance(window, list) and len(window) == 2:
            bounds = tuple(_bound(b, f'{here}.window_s') for b in window)
        else:
            _fail(f'{here}.window_s', f'{shown(window)}: expected [start, end] or report')
        metrics.append(Metric(name, of, axis, bounds))
    return tuple(metrics)


def _bound(given: Any, where: str):
    number = real_number(given)
    if number is not None and math.isfinite(number):
        return number
    if isinstance(given, dict) and set(given) <= {'parameter', 'plus'} and 'parameter' in given:
        _parameter(given['parameter'], where)
        plus = real_number(given.get('plus', 0.0))
        if plus is None or not math.isfinite(plus):
            _fail(where, f'plus = {shown(given.get("plus"))}: expected a number [s]')
        return (given['parameter'], plus)
    _fail(where, f'{shown(given)}: a bound is a time [s] or {{parameter: <role>.<name>, '
          'plus: <s>}')


def _window(metric: Metric, config: ExperimentConfig, values: Dict[str, Dict[str, Any]],
            where: str) -> Tuple[float, float]:
    bounds = []
    for index, bound in enumerate(metric.window_s):
        if bound == 'report':
            bounds.append(config.report_window_s[index])
        elif isinstance(bound, tuple):
            role, parameter = bound[0].split('.', 1)
            value = real_number(values[role][parameter])
            if value is None:
                _fail(where, f'{bound[0]} = {shown(values[role][parameter])} is no number')
            bounds.append(value + bound[1])
        else:
            bounds.append(bound)
    start, end = bounds
    if not 0.0 <= start < end or start >= config.duration_s:
        _fail(where, f'window [{start:g}, {end:g}] s: expected 0 <= start < end and start < '
              f'duration_s = {config.duration_s:g}')
    return start, end


def _experiment_path(name: Any, root: Path, where: str) -> Path:
    if not isinstance(name, str) or not name:
        _fail(where, f'{shown(name)}: expected an experiment file\'s name or path')
    if name.endswith(('.yaml', '.yml')) or '/' in name:
        path = Path(name) if Path(name).is_absolute() else root / name
        return path
    local = root / 'config' / 'experiments' / f'{name}.yaml'
    return local if local.is_file() else find_experiment(name)


def _template(path: Path, duration: Optional[float], where: str) -> ExperimentConfig:
    """The experiment with every node parameter resolved from its params files and
    overrides, checked as the node checks them."""
    try:
        config = load_experiment(path, None if duration is None else {'duration_s': duration})
        nodes = dict(config.nodes)
        for role, table in ROLES.items():
            node = nodes[role]
            values = node.values(table)
            nodes[role] = replace(node, params_files=(), parameters=values)
    except ConfigError as error:
        _fail(where, str(error))
    return replace(config, nodes=nodes)


def _random_draws(given: Any, where: str) -> Tuple[List[Dict[str, Any]], List[str]]:
    """The draws (each {parameter: value}) and the drawn parameters' names."""
    if not isinstance(given, dict) or not set(given) <= {'count', 'seed', 'parameters'}:
        _fail(where, 'expected {count: N, seed: S, parameters: {<role>.<name>: '
              '{uniform: [low, high]} or {integers: [low, high]} or {choice: [...]}}}')
    count, seed, parameters = given.get('count'), given.get('seed', 0), given.get('parameters')
    if not isinstance(count, int) or isinstance(count, bool) or count < 1:
        _fail(f'{where}.count', f'{shown(count)}: expected an integer >= 1')
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        _fail(f'{where}.seed', f'{shown(seed)}: expected an integer >= 0')
    if not isinstance(parameters, dict) or not parameters:
        _fail(f'{where}.parameters', 'expected at least one parameter to draw')
    rng = np.random.default_rng(seed)
    draws: List[Dict[str, Any]] = [{} for _ in range(count)]
    for name, law in parameters.items():
        here = f'{where}.parameters.{name}'
        if not isinstance(law, dict) or len(law) != 1:
            _fail(here, f'{shown(law)}: expected {{uniform: [low, high]}}, {{integers: '
                  '[low, high]}} or {choice: [values]}')
        (kind, arguments), = law.items()
        if kind == 'choice' and isinstance(arguments, list) and arguments:
            for value in arguments:
                _checked(name, value, here)
            picks = rng.integers(0, len(arguments), count)
            values = [arguments[int(i)] for i in picks]
        elif kind in ('uniform', 'integers') and isinstance(arguments, list) \
                and len(arguments) == 2:
            low, high = arguments
            for value in arguments:
                _checked(name, value, here)
            if not low < high:
                _fail(here, f'{kind}: [{low!r}, {high!r}]: expected low < high')
            values = ([float(v) for v in rng.uniform(low, high, count)] if kind == 'uniform'
                      else [int(v) for v in rng.integers(low, high, count, endpoint=True)])
        else:
            _fail(here, f'{shown(law)}: expected {{uniform: [low, high]}}, {{integers: '
                  '[low, high]}} or {choice: [values]}')
        for draw, value in zip(draws, values, strict=True):
            draw[name] = value
    return draws, list(parameters)


def _seeds(given: Any, default: int, where: str) -> List[int]:
    if given is None:
        return [default]
    seeds = _values(given, where)
    for seed in seeds:
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
            _fail(where, f'{shown(seed)}: a seed is an integer in [0, 2^63)')
    return seeds


def _project_root(path: Path) -> Path:
    parents = [p for p in path.resolve().parents if p.name == 'config']
    return parents[0].parent if parents else path.resolve().parent


def load_spec(path, root: Optional[Path] = None) -> SweepSpec:
    """Read and validate a sweep spec (see the module docstring) and list its cases.

    ``root``: the project root its relative experiment paths start from (default: the
    parent of the spec's ``config/`` directory, else the spec's own directory).

    Raises
    ------
    SweepSpecError
        One line naming the file, the key, the value and what is allowed.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding='utf-8')
        document = yaml.safe_load(text)
    except OSError as error:
        raise SweepSpecError(f'{path}: cannot read ({error.strerror})') from None
    except (yaml.YAMLError, UnicodeDecodeError, ValueError) as error:
        raise SweepSpecError(f'{path}: not valid YAML ({" ".join(str(error).split())})'
                             ) from None
    if not isinstance(document, dict) or not isinstance(document.get('sweep'), dict):
        _fail(str(path), "expected a mapping with key 'sweep'")
    section = document['sweep']
    where = str(path)
    unknown = sorted(set(section) - _TOP_KEYS, key=repr)
    if unknown:
        _fail(where, f'unknown key {unknown[0]!r}; allowed: ' + ', '.join(sorted(_TOP_KEYS)))
    root = _project_root(path) if root is None else Path(root)
    name = section.get('name', path.stem)
    if not isinstance(name, str) or not name.replace('_', '').replace('-', '').isalnum():
        _fail(f'{where}: name', f'{shown(name)}: letters, digits, _ and - only')
    duration = section.get('duration_s')
    if duration is not None and (real_number(duration) is None
                                 or not 0 < real_number(duration) <= 86400):
        _fail(f'{where}: duration_s', f'{shown(duration)}: expected a number in (0, 86400]')

    given = section.get('experiment')
    experiments = given if isinstance(given, list) else [given]
    if not experiments:
        _fail(f'{where}: experiment', 'no experiment: an empty grid runs nothing')
    templates = {}
    for experiment in experiments:
        if not isinstance(experiment, str) or experiment in templates:
            _fail(f'{where}: experiment', f'{shown(experiment)}: expected distinct names')
        templates[experiment] = _template(
            _experiment_path(experiment, root, f'{where}: experiment'),
            None if duration is None else float(duration), f'{where}: experiment')

    fixed = _overrides(section.get('set') or {}, f'{where}: set')
    axes: List[Tuple[str, str]] = []
    levels: List[List[Tuple[Dict[str, Any], Dict[str, Dict[str, Any]]]]] = []
    column_types: Dict[str, str] = {}
    if isinstance(given, list):
        axes.append(('experiment', 'label'))
    grid = section.get('grid')
    if grid is not None:
        if not isinstance(grid, dict) or not grid:
            _fail(f'{where}: grid', 'no axes: an empty grid runs nothing')
        for axis, entry in grid.items():
            here = f'{where}: grid.{axis}'
            if isinstance(axis, str) and '.' in axis:
                _parameter(axis, f'{where}: grid')
                values = _values(entry, here)
                level = [({axis: _column(v)}, _overrides({axis: v}, f'{where}: grid'))
                         for v in values]
                axes.append((axis, 'number' if _kind(values) in ('int', 'float') else 'label'))
                column_types[axis] = _kind([_column(v) for v in values])
            elif isinstance(axis, str) and axis.isidentifier() and isinstance(entry, dict):
                if axis in RESERVED_COLUMNS:
                    _fail(here, 'a named axis may not be called ' + ', '.join(RESERVED_COLUMNS))
                if not entry:
                    _fail(here, 'no labels: an empty grid runs nothing')
                level = [({axis: str(label)}, _overrides(values or {}, f'{here}.{label}'))
                         for label, values in entry.items()]
                axes.append((axis, 'label'))
                column_types[axis] = 'str'
            else:
                _fail(here, 'an axis is a <role>.<parameter> with a list of values, or a '
                      'named axis (a word) mapping labels to overrides')
            levels.append(level)
    draws: List[Dict[str, Any]] = [{}]
    drawn: List[str] = []
    if section.get('random') is not None:
        draws, drawn = _random_draws(section['random'], f'{where}: random')
        for name in drawn:
            axes.append((name, 'number' if _kind([d[name] for d in draws]) in ('int', 'float')
                         else 'label'))
            column_types[name] = _kind([_column(d[name]) for d in draws])
    metrics = _metrics(section.get('metrics'), f'{where}: metrics')
    nodes_every = _nodes_every(section.get('through_nodes', False), f'{where}: through_nodes')
    batch = section.get('batch_size')
    if batch is not None and (isinstance(batch, bool) or not isinstance(batch, int)
                              or not 1 <= batch <= 10000):
        _fail(f'{where}: batch_size', f'{shown(batch)}: expected an integer in [1, 10000]')

    cases: List[Case] = []
    for experiment, template in templates.items():
        seeds = _seeds(section.get('seeds'), template.seed, f'{where}: seeds')
        for combination in itertools.product(*levels):
            for number, draw in enumerate(draws):
                columns: Dict[str, Any] = {'experiment': experiment}
                parts = [fixed]
                for labels, overrides in combination:
                    columns.update(labels)
                    parts.append(overrides)
                if drawn:
                    columns['draw'] = number
                    columns.update({name: _column(value) for name, value in draw.items()})
                    parts.append(_overrides(draw, f'{where}: random'))
                overrides = _merge(*parts)
                values = {role: {**template.nodes[role].parameters, **overrides.get(role, {})}
                          for role in ROLES}
                windows = tuple(_window(m, template, values, f'{where}: metrics.{m.name}')
                                for m in metrics)
                for seed in seeds:
                    index = len(cases)
                    nodes = nodes_every > 0 and index % nodes_every == 0
                    cases.append(Case(index, experiment, overrides, seed,
                                      {**columns, 'seed': seed, 'through_nodes': nodes},
                                      windows, nodes))
    return SweepSpec(name, path, text, templates, metrics, tuple(axes), tuple(cases), batch,
                     column_types, nodes_every)


def _nodes_every(given: Any, where: str) -> int:
    """``through_nodes``: true (1, every case), false (0) or {every: N} (N >= 1)."""
    if isinstance(given, bool):
        return int(given)
    every = given.get('every') if isinstance(given, dict) and set(given) == {'every'} else None
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        _fail(where, f'{shown(given)}: expected true, false or {{every: N}} with N an integer '
              '>= 1 (cases 0, N, 2N, ... through the nodes)')
    return every
