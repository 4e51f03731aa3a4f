"""Declaring a node's parameters once, with descriptors, and failing clearly on bad values.

Each node lists its parameters as :class:`ParamSpec` entries. :func:`declare_parameters`
declares them with a descriptor (description with unit, range, read-only for structural
ones) so ``ros2 param describe`` shows them, checks every value the params file or the
command line gave, and raises :class:`~pos_common.errors.ConfigError` with one line naming
the parameter, the value and what is allowed. A name the node does not declare, from any
override source (a params file's own or ``/**`` section, ``-p``), is an error too: a typo
must not silently leave a default in place. rclpy's own parameters (``use_sim_time``,
``start_type_description_service``, QoS overrides) are allowed, so a ``ros2 param dump``
loads back.
"""

import array
from typing import Any, Dict, Iterable

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterException)
from rclpy.node import Node

from pos_common.errors import ConfigError
from pos_common.param_spec import (RCLPY_OWN_PARAMETERS, ParamSpec, check_value,
                                   rclpy_own_parameter)

__all__ = ['ParamSpec', 'declare_parameters', 'check_value', 'descriptor', 'NODE_OPTIONS',
           'RCLPY_OWN_PARAMETERS', 'rclpy_own_parameter', 'given_overrides']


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


#: Keyword arguments every node of the suite passes to ``Node.__init__``: rclpy then declares
#: every override that reaches the node (params files, ``-p``, from the arguments given to
#: ``rclpy.init``), so :func:`declare_parameters` sees them through the public parameter API
#: and can refuse a name the node does not have, whichever way it came.
NODE_OPTIONS = {'automatically_declare_parameters_from_overrides': True}


def given_overrides(node: Node) -> Dict[str, Any]:
    """The override values that reached ``node`` (created with :data:`NODE_OPTIONS`), by
    name, rclpy's own parameters left out."""
    names = [name for name in node.list_parameters([], 0).names
             if not rclpy_own_parameter(name)]
    return {parameter.name: parameter.value for parameter in node.get_parameters(names)}


def declare_parameters(node: Node, specs: Iterable[ParamSpec]) -> Dict[str, Any]:
    """Declare ``specs`` on ``node`` and return their values by name.

    Raises
    ------
    ConfigError
        A value has the wrong type or is out of range, or the params file names a
        parameter the node does not have.
    """
    specs = list(specs)
    known = {spec.name for spec in specs}
    given = given_overrides(node)
    unknown = sorted(set(given) - known)
    if unknown:
        raise ConfigError(f"unknown parameter '{unknown[0]}' for node '{node.get_name()}': "
                          f"known parameters are {', '.join(sorted(known))}")
    values: Dict[str, Any] = {}
    for spec in specs:
        value = given.get(spec.name)
        if value is not None:
            value = list(value) if isinstance(value, array.array) else value
            check_value(spec, value)
            # Declared by rclpy without a descriptor: declared again with the spec's (the
            # override is applied again by declare_parameter).
            node.undeclare_parameter(spec.name)
        try:
            parameter = node.declare_parameter(spec.name, spec.default, descriptor(spec))
        except (InvalidParameterTypeException, InvalidParameterValueException,
                ParameterException) as error:
            raise ConfigError(f"parameter '{spec.name}' = {value!r}: expected {spec.allowed}"
                              f' ({error})') from None
        value = parameter.value
        values[spec.name] = list(value) if isinstance(value, array.array) else value
    return values
