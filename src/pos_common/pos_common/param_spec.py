"""Parameter specifications, ROS-free: types, ranges, choices, and one-line errors.

:class:`ParamSpec` lists one parameter of a node; :func:`check_value` checks a value against
it; :func:`params_file_values` reads a node's section of a ROS 2 params file and checks it
the way the node will, so the orchestrator and ROS-free tests can use the same files as the
nodes. :mod:`pos_common.params` declares the specs on a node.
"""

import array
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Iterable, Optional, Sequence, Tuple, Union

import yaml

from pos_common.errors import ConfigError

__all__ = ['ParamSpec', 'SpecTable', 'check_value', 'check_fields', 'parameter_fields',
           'params_file_values', 'flatten_parameters', 'RCLPY_OWN_PARAMETERS',
           'rclpy_own_parameter', 'real_number', 'shown']

#: Parameters rclpy declares on every node itself (``ros2 param dump`` writes them, so a dump
#: must load back): allowed in every override source.
RCLPY_OWN_PARAMETERS = ('use_sim_time', 'start_type_description_service')


def rclpy_own_parameter(name: str) -> bool:
    """Whether ``name`` is one of rclpy's own parameters (QoS overrides included)."""
    return name in RCLPY_OWN_PARAMETERS or name.startswith('qos_overrides.')


def real_number(value: Any) -> Optional[float]:
    """``value`` as a float if it is a number a float holds, else None.

    An int or a float, not a bool (YAML's true is no number here); NaN and ±inf are returned
    as they are, for the caller's range check. An integer beyond a float's range (YAML reads
    10**401 exactly) is None: ``float()`` of it, or ``math.isnan``, raises OverflowError.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    try:
        return float(value)
    except OverflowError:
        return None


def shown(value: Any, limit: int = 40) -> str:
    """``repr(value)`` for an error line, a long one cut (a 401-digit integer: its first
    digits and its length)."""
    text = repr(value)
    return text if len(text) <= limit else f'{text[:limit - 20]}... ({len(text)} characters)'


_TYPE_NAMES = {bool: 'a boolean', int: 'an integer', float: 'a double', str: 'a string'}


@dataclass(frozen=True)
class ParamSpec:
    """One parameter of a node.

    Attributes
    ----------
    name : str
        Parameter name (dots for groups, e.g. ``pid_x.kp_v_per_rad``).
    default : bool | int | float | str | list
        Default value; its Python type is the parameter's type.
    description : str
        What it is, with its unit.
    minimum, maximum : float, optional
        Inclusive range for numbers.
    choices : sequence of str, optional
        Allowed values for strings.
    read_only : bool
        Structural parameters cannot change after start.
    """

    name: str
    default: Any
    description: str
    minimum: Optional[float] = None
    maximum: Optional[float] = None
    choices: Optional[Sequence[str]] = None
    read_only: bool = True

    @property
    def allowed(self) -> str:
        """Human-readable statement of the allowed values."""
        kind = _TYPE_NAMES.get(type(self.default), 'a list')
        if self.choices is not None:
            return 'one of ' + ', '.join(repr(c) for c in self.choices)
        if self.minimum is not None and self.maximum is not None:
            return f'{kind} in [{self.minimum:g}, {self.maximum:g}]'
        if self.minimum is not None:
            return f'{kind} >= {self.minimum:g}'
        if self.maximum is not None:
            return f'{kind} <= {self.maximum:g}'
        return kind


def check_value(spec: ParamSpec, value: Any) -> None:
    """Raise ConfigError unless ``value`` is allowed for ``spec``."""
    if isinstance(spec.default, list):
        _check_list(spec, value)
        return
    expected = type(spec.default)
    ok_type = isinstance(value, expected) and not (
        expected is not bool and isinstance(value, bool))
    if expected is float and isinstance(value, int) and not isinstance(value, bool):
        ok_type = False  # ROS parameters are typed: 1 is an integer, 1.0 a double
    if not ok_type:
        raise ConfigError(f"parameter '{spec.name}' = {value!r} "
                          f'({type(value).__name__}): expected {spec.allowed}'
                          + (' (write a decimal point, e.g. 1.0)'
                             if expected is float and isinstance(value, int) else '')
                          + (" (quote it: YAML reads a bare y, n, yes, no, on or off as a "
                             'boolean)' if expected is str and isinstance(value, bool) else ''))
    if spec.choices is not None and value not in spec.choices:
        raise ConfigError(f"parameter '{spec.name}' = {value!r}: allowed {spec.allowed}")
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if value != value:  # NaN
            raise ConfigError(f"parameter '{spec.name}' = {value!r}: allowed {spec.allowed}")
        if ((spec.minimum is not None and value < spec.minimum)
                or (spec.maximum is not None and value > spec.maximum)):
            raise ConfigError(f"parameter '{spec.name}' = {value!r}: allowed {spec.allowed}")


def _check_list(spec: ParamSpec, value: Any) -> None:
    """Lists: the element type of the default, each element in range."""
    element_type = type(spec.default[0]) if spec.default else float
    kind = {float: 'doubles', int: 'integers', str: 'strings', bool: 'booleans'}[element_type]
    bounds = ''
    if spec.minimum is not None or spec.maximum is not None:
        low = f'{spec.minimum:g}' if spec.minimum is not None else '-inf'
        high = f'{spec.maximum:g}' if spec.maximum is not None else 'inf'
        bounds = f' in [{low}, {high}]'
    allowed = f'a list of {kind}{bounds}'
    items = list(value) if isinstance(value, (list, tuple, array.array)) else None
    if items is None or not items or not all(
            isinstance(item, element_type) and not (element_type is not bool
                                                    and isinstance(item, bool))
            for item in items):
        raise ConfigError(f"parameter '{spec.name}' = {value!r}: expected a non-empty "
                          f'{allowed[2:]}' + (' (write decimal points, e.g. [1.0, 2.0])'
                                              if element_type is float else ''))
    for item in items:
        if isinstance(item, (int, float)) and not isinstance(item, bool) and (
                item != item or (spec.minimum is not None and item < spec.minimum)
                or (spec.maximum is not None and item > spec.maximum)):
            raise ConfigError(f"parameter '{spec.name}' = {items!r}: allowed {allowed}")


class SpecTable:
    """A node's parameters by name: the one source of each default and range.

    The configuration dataclasses of the cores take their defaults from here
    (``table.default('mvstc.rho')``) and check their fields against the same specs
    (:func:`check_fields`), so a default or a range is written once.
    """

    def __init__(self, specs: Iterable[ParamSpec]):
        self.specs: Tuple[ParamSpec, ...] = tuple(specs)
        self.by_name: Dict[str, ParamSpec] = {spec.name: spec for spec in self.specs}

    def __iter__(self):
        return iter(self.specs)

    def __getitem__(self, name: str) -> ParamSpec:
        return self.by_name[name]

    def __contains__(self, name: str) -> bool:
        return name in self.by_name

    def default(self, name: str) -> Any:
        """The default of ``name`` (a tuple for a list parameter, so it can be a dataclass
        field default)."""
        value = self.by_name[name].default
        return tuple(value) if isinstance(value, list) else value

    def defaults(self) -> Dict[str, Any]:
        """Every parameter's default by name (lists copied)."""
        return {spec.name: list(spec.default) if isinstance(spec.default, list)
                else spec.default for spec in self.specs}


def check_fields(config: Any, fields: Dict[str, Union[ParamSpec, tuple]],
                 error: type = ConfigError) -> None:
    """Check dataclass fields against the specs they come from; raise ``error`` on the first
    bad one, with :func:`check_value`'s one line.

    ``fields`` maps a field name to ``(table, parameter name)`` or ``(table, parameter name,
    scale)``, the field holding ``scale`` × the parameter's value (a field in rad for a
    parameter in µrad has scale 1e-6), or to a ParamSpec itself. An integer in a field of a
    double parameter is accepted as that double (Python code may write 5 for 5.0).
    """
    for field_name, source in fields.items():
        if isinstance(source, ParamSpec):
            spec, scale = source, 1.0
        else:
            table, name, *rest = source
            spec, scale = table[name], (rest[0] if rest else 1.0)
        value = getattr(config, field_name)
        if isinstance(value, tuple):
            value = list(value)
        if scale != 1.0:
            value = ([v / scale for v in value] if isinstance(value, list) else value / scale)
        if isinstance(spec.default, float) and isinstance(value, int) \
                and not isinstance(value, bool):
            value = float(value)
        if isinstance(spec.default, list) and spec.default and isinstance(
                spec.default[0], float) and isinstance(value, list):
            value = [float(v) if isinstance(v, int) and not isinstance(v, bool) else v
                     for v in value]
        try:
            check_value(spec, value)
        except ConfigError as problem:
            raise error(str(problem)) from None


def parameter_fields(table: SpecTable, prefix: str = '', error: type = ConfigError,
                     names: Optional[Dict[str, str]] = None,
                     scales: Optional[Dict[str, float]] = None):
    """Class decorator (write it below ``@dataclass``): the fields of a configuration
    dataclass take their defaults and ranges from the parameters they come from.

    A field ``f`` comes from parameter ``names[f]``, or else ``prefix + f`` if ``table`` has
    it; it holds ``scales[f]`` × the parameter's value (1 by default). Such a field gets the
    parameter's default (scaled) unless the class gives one, and ``__post_init__`` checks it
    against the spec (:func:`check_fields`, raising ``error``) before the class's own
    ``__post_init__`` (cross-field rules) runs. ``cls.PARAMETER_NAMES`` maps the fields to
    their parameters.
    """
    names = names or {}
    scales = scales or {}

    def decorate(cls):
        mapping, parameter_names = {}, {}
        for field_name in cls.__dict__.get('__annotations__', {}):
            name = names.get(field_name, prefix + field_name)
            if name not in table:
                continue
            scale = scales.get(field_name, 1.0)
            mapping[field_name] = (table, name, scale)
            parameter_names[field_name] = name
            if field_name not in cls.__dict__:
                default = table.default(name)
                if scale != 1.0:
                    default = (tuple(v * scale for v in default) if isinstance(default, tuple)
                               else default * scale)
                setattr(cls, field_name, default)
        own = cls.__dict__.get('__post_init__')

        def __post_init__(self):
            check_fields(self, mapping, error)
            if own is not None:
                own(self)

        cls.__post_init__ = __post_init__
        cls.PARAMETER_NAMES = parameter_names
        return cls
    return decorate


def flatten_parameters(tree: dict, prefix: str = '') -> Dict[str, Any]:
    """``{'a': {'b': 1}}`` → ``{'a.b': 1}`` (ROS parameter names use dots for groups)."""
    flat: Dict[str, Any] = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            flat.update(flatten_parameters(value, f'{prefix}{key}.'))
        else:
            flat[f'{prefix}{key}'] = value
    return flat


def _section_match(key, fqn: str) -> Optional[str]:
    """'exact', 'wildcard' or None: whether params-file section ``key`` applies to the node
    ``fqn`` (rcl's rules: a key without a leading / is absolute; ``/**`` matches any tokens,
    none included, ``/*`` exactly one)."""
    if not isinstance(key, str) or not key:
        return None
    text = key if key.startswith('/') else '/' + key
    if '*' not in text:
        return 'exact' if text == fqn else None
    pattern = re.escape(text).replace(r'/\*\*', '(?:/[^/]+)*').replace(r'/\*', '/[^/]+')
    return 'wildcard' if re.fullmatch(pattern, fqn) else None


def params_file_values(paths, node_name: str, specs: Iterable[ParamSpec],
                       overrides: Optional[Dict[str, Any]] = None) -> Dict[str, Any]:
    """The values a node named ``node_name`` would get from the params file(s) ``paths``.

    Defaults of ``specs``, replaced file by file (later files win, as with several
    ``--params-file``) by each file's sections whose key matches the node with wildcards
    (``/**``, ``/**/plant``: rcl's ``/**`` any namespace, ``/*`` one token) and then the
    node's own section, then by ``overrides``; every value is checked. ``node_name`` is the
    node's name or fully qualified name (``/stage_a/plant``). Unknown names are errors, as
    in the node (rclpy's own parameters allowed).

    Raises
    ------
    ConfigError
        One line naming the file, the parameter, the value and what is allowed.
    """
    specs = {spec.name: spec for spec in specs}
    values = {name: spec.default for name, spec in specs.items()}
    if paths is None:
        paths = []
    elif isinstance(paths, (str, Path)):
        paths = [paths]
    fqn = '/' + node_name.lstrip('/')
    layers = []
    for path in paths:
        try:
            document = yaml.safe_load(Path(path).read_text(encoding='utf-8')) or {}
        except OSError as error:
            raise ConfigError(f'{path}: cannot read params file ({error.strerror})') from None
        except (yaml.YAMLError, UnicodeDecodeError, RecursionError) as error:
            raise ConfigError(f'{path}: params file is not valid YAML text ('
                              + ' '.join(str(error).split()) + ')') from None
        if not isinstance(document, dict):
            raise ConfigError(f'{path}: params file: expected a mapping of node names to '
                              f'{{ros__parameters: ...}}, got a {type(document).__name__}')
        matches = {key: _section_match(key, fqn) for key in document}
        for key, section in document.items():
            if matches[key] is not None and not (
                    isinstance(section, dict)
                    and isinstance(section.get('ros__parameters') or {}, dict)):
                raise ConfigError(f'{path}: params file: {key}: expected '
                                  '{ros__parameters: {name: value, ...}}')
        for kind in ('wildcard', 'exact'):
            layers += [(path, section.get('ros__parameters') or {})
                       for key, section in document.items() if matches[key] == kind]
    layers.append(('overrides', overrides or {}))
    for where, section in layers:
        for name, value in flatten_parameters(section).items():
            if name not in specs:
                if not rclpy_own_parameter(name):
                    raise ConfigError(f"{where}: unknown parameter '{name}' for node "
                                      f"'{node_name}'")
                continue
            try:
                check_value(specs[name], value)
            except ConfigError as error:
                raise ConfigError(f'{where}: {error}') from None
            values[name] = value
    return values
