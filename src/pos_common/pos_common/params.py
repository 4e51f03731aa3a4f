"""Declaring a node's parameters once, with descriptors, and failing clearly on bad values.

Each node lists its parameters as :class:`ParamSpec` entries. :func:`declare_parameters`
declares them with a descriptor (description with unit, range, read-only for structural
ones) so ``ros2 param describe`` shows them, checks every value the params file or the
command line gave, and raises :class:`~pos_common.errors.ConfigError` with one line naming
the parameter, the value and what is allowed. A name in the params file that the node does
not declare is an error too: a typo must not silently leave a default in place.
"""

import array
import sys
from typing import Any, Dict, Iterable, Sequence

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterException)
from rclpy.node import Node
import yaml

from pos_common.errors import ConfigError
from pos_common.param_spec import ParamSpec, check_value, flatten_parameters

__all__ = ['ParamSpec', 'declare_parameters', 'check_value', 'descriptor']


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The rcl_interfaces ParameterDescriptor of ``spec`` (what ``ros2 param describe``
    shows): description with the unit and the choices, read-only flag, range."""
    text = spec.description
    if spec.choices is not None:
        text += ' (' + spec.allowed + ')'
    result = ParameterDescriptor(description=text, read_only=spec.read_only)
    if isinstance(spec.default, bool):
        return result
    if isinstance(spec.default, int) and (spec.minimum is not None
                                          or spec.maximum is not None):
        result.integer_range = [IntegerRange(
            from_value=int(spec.minimum if spec.minimum is not None else -2**63),
            to_value=int(spec.maximum if spec.maximum is not None else 2**63 - 1),
            step=0)]
    elif isinstance(spec.default, float) and (spec.minimum is not None
                                              or spec.maximum is not None):
        result.floating_point_range = [FloatingPointRange(
            from_value=float(spec.minimum if spec.minimum is not None else -1e308),
            to_value=float(spec.maximum if spec.maximum is not None else 1e308),
            step=0.0)]
    return result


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
            parameter = node.declare_parameter(spec.name, spec.default, descriptor(spec))
        except (InvalidParameterTypeException, InvalidParameterValueException,
                ParameterException) as error:
            raise ConfigError(f"parameter '{spec.name}' = {given!r}: expected {spec.allowed}"
                              f' ({error})') from None
        value = parameter.value
        values[spec.name] = list(value) if isinstance(value, array.array) else value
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
                names |= set(flatten_parameters(section.get('ros__parameters', {})))
    return names
