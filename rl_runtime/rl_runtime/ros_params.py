"""Declares a :class:`~rl_core.config.ValidatedConfig` as ROS parameters, in one block.

Each field becomes a parameter whose descriptor carries the field's doc, its range and whether
it may change at runtime (others are read-only). Values are validated once, at start-up, by the
config class itself; runtime changes go through :func:`apply_runtime_changes`.
"""
from __future__ import annotations

import dataclasses

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType, SetParametersResult)
from rclpy.parameter import Parameter
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterException, ParameterUninitializedException)

from rl_core.config import (ConfigError, ValidatedConfig, build_configs, describe_range,
                            type_name)

_TYPES = {'bool': ParameterType.PARAMETER_BOOL, 'int': ParameterType.PARAMETER_INTEGER,
          'float': ParameterType.PARAMETER_DOUBLE, 'str': ParameterType.PARAMETER_STRING,
          'tuple[str, ...]': ParameterType.PARAMETER_STRING_ARRAY,
          'tuple[float, ...]': ParameterType.PARAMETER_DOUBLE_ARRAY}
# An empty list carries no element type; such defaults are declared by type instead.
_EMPTY_ARRAY_TYPES = {'tuple[str, ...]': Parameter.Type.STRING_ARRAY}


def describe_field(field: dataclasses.Field) -> str:
    """A parameter's description: the field's doc, its choices and its range."""
    meta = field.metadata
    doc = meta['doc']
    if meta.get('choices'):
        doc += f' One of: {", ".join(map(str, meta["choices"]))}.'
    is_array = type_name(field).startswith('tuple[')
    if meta.get('low') is not None or meta.get('high') is not None:
        doc += f' Range {describe_range(field)}{" for every element" if is_array else ""}.'
    return doc


def _descriptor(field: dataclasses.Field, managed: bool = False) -> ParameterDescriptor:
    meta = field.metadata
    # A managed node's parameters change in its unconfigured state (rl_runtime.managed guards
    # them), so none is read-only to rclpy.
    desc = ParameterDescriptor(description=describe_field(field), type=_TYPES[type_name(field)],
                               read_only=not (managed or meta.get('runtime')))
    if type_name(field) in ('float', 'tuple[float, ...]'):
        # `-p epsilon:=1` (or `[1, 0]`) in YAML or on the command line is an integer (array),
        # which rclpy refuses for a double; let it through and let the config check the value
        # (it takes a whole number as a float and refuses anything that is not a number).
        desc.dynamic_typing = True
    # The descriptor range is advisory for tools; open bounds are enforced by the config.
    low, high = meta.get('low'), meta.get('high')
    if type_name(field) == 'float' and low is not None and high is not None:
        desc.floating_point_range = [FloatingPointRange(from_value=float(low),
                                                        to_value=float(high), step=0.0)]
    elif type_name(field) == 'int' and low is not None and high is not None:
        desc.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=0)]
    return desc


def default_value(field: dataclasses.Field):
    if field.default_factory is not dataclasses.MISSING:
        return list(field.default_factory())
    return field.default


def declare_configs(node, parameter_configs, *, managed: bool = False) -> list:
    """Declares every field of the configs ``parameter_configs(values)`` names for the node's
    overrides (``-p``, ``--params-file``) on ``node``, in one block, and returns the configs
    :func:`rl_core.config.build_configs` makes of the values: the one start-up check of every
    node. Raises :class:`ConfigError` naming the parameter on any bad value, type or name.

    ``managed`` (rl_runtime.managed): none is read-only, and a parameter declared already is
    read as it stands now (the node configured again, perhaps after a ``param set``)."""
    # rclpy offers no public listing of the overrides, nor of what it declared itself
    # (use_sim_time, start_type_description_service).
    overrides = {name: p.value for name, p in node._parameter_overrides.items()}  # noqa: SLF001
    rclpy_own = (*node._parameters, 'qos_overrides.')  # noqa: SLF001
    values = dict(overrides)
    if managed:
        values.update(_current_values(node))
    config_classes = parameter_configs(values)
    for config_cls in config_classes:
        values.update(_declare(node, config_cls, managed))
    return build_configs(config_classes, values, node.get_name(), also=rclpy_own)


def _current_values(node) -> dict:
    values = {}
    for name in node._parameters:  # noqa: SLF001
        try:
            values[name] = node.get_parameter(name).value
        except ParameterUninitializedException:   # declared without a value
            continue
    return values


def _declare(node, config_cls: type[ValidatedConfig], managed: bool = False) -> dict:
    """The values of ``config_cls``'s fields, declared as parameters with their descriptors
    (``managed``: one declared already is read as it stands)."""
    values = {}
    for field in dataclasses.fields(config_cls):
        name = field.name
        if managed and node.has_parameter(name):
            try:
                value = node.get_parameter(name).value
            except ParameterUninitializedException:   # declared without a value
                value = None
            values[name] = () if value is None and default_value(field) == [] else value
            continue
        default = default_value(field)
        descriptor = _descriptor(field, managed)
        empty_array = default == []
        if empty_array:
            # Dynamically typed parameters take a value (None: not set), the others a type.
            default = None if descriptor.dynamic_typing else _EMPTY_ARRAY_TYPES[type_name(field)]
        try:
            value = node.declare_parameter(name, default, descriptor).value
        except (InvalidParameterTypeException, InvalidParameterValueException,
                ParameterException) as exc:
            detail = str(exc)
            detail = detail[:-len(name) - 2] if detail.endswith(': ' + name) else detail
            raise ConfigError(name, detail) from None
        values[name] = () if value is None and empty_array else value
    return values


def apply_runtime_changes(config: ValidatedConfig, parameters, prefix: str = ''):
    """Validates a batch of parameter changes against the config.

    Returns ``(result, new_config)``; ``new_config`` is None when the change is refused.
    """
    by_name = {f.name: f for f in dataclasses.fields(config)}
    changes = {}
    for p in parameters:
        name = p.name[len(prefix):] if p.name.startswith(prefix) else p.name
        field = by_name.get(name)
        if field is None:
            continue  # not ours (use_sim_time and friends)
        if not field.metadata.get('runtime'):
            return SetParametersResult(successful=False,
                                       reason=f"parameter '{name}' is read-only"), None
        changes[name] = p.value
    try:
        new_config = config.replace(**changes) if changes else config
    except ConfigError as exc:
        return SetParametersResult(successful=False, reason=str(exc)), None
    return SetParametersResult(successful=True), new_config
