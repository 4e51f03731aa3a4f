"""Declaring a node's parameters once, with descriptors, and failing clearly on bad values.

Each node lists its parameters as :class:`ParamSpec` entries. :func:`declare_parameters`
declares them with a descriptor (description with unit, range, read-only for structural
ones) so ``ros2 param describe`` shows them, checks every value the params file or the
command line gave, and raises :class:`~pos_common.errors.ConfigError` with one line naming
the parameter, the value and what is allowed. A name in the params file that the node does
not declare is an error too: a typo must not silently leave a default in place.
"""

import sys
from dataclasses import dataclass
from typing import Any, Dict, Iterable, Optional, Sequence

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterException)
from rclpy.node import Node
import yaml

from pos_common.errors import ConfigError

__all__ = ['ParamSpec', 'declare_parameters', 'check_value']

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

    def descriptor(self) -> ParameterDescriptor:
        text = self.description
        if self.choices is not None:
            text += ' (' + self.allowed + ')'
        descriptor = ParameterDescriptor(description=text, read_only=self.read_only)
        if isinstance(self.default, bool):
            return descriptor
        if isinstance(self.default, int) and (self.minimum is not None
                                              or self.maximum is not None):
            descriptor.integer_range = [IntegerRange(
                from_value=int(self.minimum if self.minimum is not None else -2**63),
                to_value=int(self.maximum if self.maximum is not None else 2**63 - 1),
                step=0)]
        elif isinstance(self.default, float) and (self.minimum is not None
                                                  or self.maximum is not None):
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(self.minimum if self.minimum is not None else -1e308),
                to_value=float(self.maximum if self.maximum is not None else 1e308),
                step=0.0)]
        return descriptor


def check_value(spec: ParamSpec, value: Any) -> None:
    """Raise ConfigError unless ``value`` is allowed for ``spec``."""
    expected = type(spec.default)
    ok_type = isinstance(value, expected) and not (
        expected is not bool and isinstance(value, bool))
    if expected is float and isinstance(value, int) and not isinstance(value, bool):
        ok_type = False  # ROS parameters are typed: 1 is an integer, 1.0 a double
    if not ok_type:
        raise ConfigError(f"parameter '{spec.name}' = {value!r} "
                          f'({type(value).__name__}): expected {spec.allowed}'
                          + (' (write a decimal point, e.g. 1.0)'
                             if expected is float and isinstance(value, int) else ''))
    if spec.choices is not None and value not in spec.choices:
        raise ConfigError(f"parameter '{spec.name}' = {value!r}: allowed {spec.allowed}")
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if value != value:  # NaN
            raise ConfigError(f"parameter '{spec.name}' = {value!r}: allowed {spec.allowed}")
        if ((spec.minimum is not None and value < spec.minimum)
                or (spec.maximum is not None and value > spec.maximum)):
            raise ConfigError(f"parameter '{spec.name}' = {value!r}: allowed {spec.allowed}")


def _override_value(node: Node, name: str) -> Any:
    overrides = getattr(node, '_parameter_overrides', {})
    if name in overrides:
        return overrides[name].value
    return None


def declare_parameters(node: Node, specs: Iterable[ParamSpec]) -> Dict[str, Any]:
    """Declare ``specs`` on ``node`` and return their values by name.

    Raises
    ------
    ConfigError
        A value has the wrong type or is out of range, or the params file names a
        parameter the node does not have.
    """
    specs = list(specs)
    values: Dict[str, Any] = {}
    for spec in specs:
        given = _override_value(node, spec.name)
        if given is not None:
            check_value(spec, given)
        try:
            parameter = node.declare_parameter(spec.name, spec.default, spec.descriptor())
        except (InvalidParameterTypeException, InvalidParameterValueException,
                ParameterException) as error:
            raise ConfigError(f"parameter '{spec.name}' = {given!r}: expected {spec.allowed}"
                              f' ({error})') from None
        values[spec.name] = parameter.value
    known = {spec.name for spec in specs} | {'use_sim_time'}
    unknown = sorted(_params_file_names_for(node, sys.argv) - known)
    if unknown:
        raise ConfigError(f"unknown parameter '{unknown[0]}' for node '{node.get_name()}': "
                          f"known parameters are {', '.join(sorted(known))}")
    return values


def _params_file_names_for(node: Node, argv: Sequence[str]) -> set:
    """Parameter names given for this node by name in the ``--params-file`` files.

    Sections for ``/**`` (values shared by several nodes) are not counted: a shared value
    need not apply to every node.
    """
    own_keys = {node.get_name(), node.get_fully_qualified_name(),
                node.get_fully_qualified_name().lstrip('/')}
    names = set()
    args = list(argv)
    for index, arg in enumerate(args[:-1]):
        if arg != '--params-file':
            continue
        try:
            with open(args[index + 1], encoding='utf-8') as stream:
                document = yaml.safe_load(stream) or {}
        except (OSError, yaml.YAMLError):
            continue  # rcl has already refused an unreadable file
        for key, section in document.items():
            if key in own_keys and isinstance(section, dict):
                names |= set(_flatten(section.get('ros__parameters', {})))
    return names


def _flatten(tree: dict, prefix: str = '') -> Iterable[str]:
    for key, value in tree.items():
        if isinstance(value, dict):
            yield from _flatten(value, f'{prefix}{key}.')
        else:
            yield f'{prefix}{key}'
