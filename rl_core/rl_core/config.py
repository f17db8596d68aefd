"""Typed, validated, immutable configs whose field docs become ROS parameter descriptions.

A config is a frozen dataclass whose fields carry ``metadata`` made by :func:`param`. The pure
code builds and validates configs with no ROS at all; :mod:`rl_runtime.ros_params` declares the
same fields as ROS parameters.
"""
from __future__ import annotations

import dataclasses
import math
import numbers
from typing import Any


class ConfigError(ValueError):
    """An invalid configuration value; ``name`` is the parameter's name."""

    def __init__(self, name: str, message: str):
        super().__init__(f"invalid parameter '{name}': {message}")
        self.name = name


def param(default: Any, doc: str, *, low: float | None = None, high: float | None = None,
          low_open: bool = False, high_open: bool = False, choices: tuple | None = None,
          runtime: bool = False):
    """A config field. ``low``/``high`` bound numbers (``*_open`` excludes the bound);
    ``choices`` lists allowed values; ``runtime`` allows changes while the node runs."""
    meta = dict(doc=doc, low=low, high=high, low_open=low_open, high_open=high_open,
                choices=choices, runtime=runtime)
    if isinstance(default, (list, tuple)):
        return dataclasses.field(default_factory=lambda: tuple(default), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def type_name(field: dataclasses.Field) -> str:
    """'bool', 'int', 'float', 'str', 'tuple[str, ...]' or 'tuple[float, ...]', whether or not
    the config module uses postponed annotations."""
    kind = field.type
    return kind if isinstance(kind, str) else (
        kind.__name__ if isinstance(kind, type) else str(kind))


# 'tuple[float, ...]' is a distinct kind: ROS has double arrays, and its elements are numbers.
_FLOAT_TUPLE = 'float tuple'
_PY_TYPES = {'bool': bool, 'int': int, 'float': float, 'str': str, 'tuple[str, ...]': tuple,
             'tuple[float, ...]': _FLOAT_TUPLE}


def _is_number(value) -> bool:
    """An int or float (numpy's included), not a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def check_field(field: dataclasses.Field, value: Any) -> Any:
    """Validates one value against its field's type and bounds; returns it normalised."""
    meta, name = field.metadata, field.name
    kind = _PY_TYPES.get(type_name(field))
    if kind is bool:
        if not isinstance(value, bool):
            raise ConfigError(name, f'expected true or false, got {value!r}')
    elif kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(name, f'expected an integer, got {value!r}')
    elif kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(name, f'expected a number, got {value!r}')
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(name, f'expected a finite number, got {value!r}')
    elif kind is str:
        if not isinstance(value, str):
            raise ConfigError(name, f'expected a string, got {value!r}')
    elif kind is tuple:
        if isinstance(value, str) or not all(isinstance(v, str) for v in value):
            raise ConfigError(name, f'expected a list of strings, got {value!r}')
        value = tuple(value)
    elif kind is _FLOAT_TUPLE:
        # Any sequence of numbers (rclpy hands double arrays over as array.array('d')).
        if isinstance(value, (str, bytes)) or not hasattr(value, '__iter__') \
                or not all(_is_number(v) for v in value):
            raise ConfigError(name, f'expected a list of numbers, got {value!r}')
        value = tuple(float(v) for v in value)
        if not all(math.isfinite(v) for v in value):
            raise ConfigError(name, f'expected finite numbers, got {list(value)!r}')
        # Bounds apply to every element.
        for i, v in enumerate(value):
            _check_bounds(field, v, f' (element {i})')
        return value
    else:  # pragma: no cover - a programming error in a config class
        raise TypeError(f'unsupported config field type {type_name(field)} for {name}')
    _check_bounds(field, value)
    choices = meta.get('choices')
    if choices is not None and value not in choices:
        raise ConfigError(name, f'{value!r} is not one of {", ".join(map(str, choices))}')
    return value


def _check_bounds(field: dataclasses.Field, value, where: str = '') -> None:
    meta, name = field.metadata, field.name
    low, high = meta.get('low'), meta.get('high')
    if low is not None and (value < low or (meta.get('low_open') and value == low)):
        raise ConfigError(name, f'{value!r}{where} is below the allowed range '
                                f'{describe_range(field)}')
    if high is not None and (value > high or (meta.get('high_open') and value == high)):
        raise ConfigError(name, f'{value!r}{where} is above the allowed range '
                                f'{describe_range(field)}')


def describe_range(field: dataclasses.Field) -> str:
    meta = field.metadata
    low = '-inf' if meta.get('low') is None else meta['low']
    high = 'inf' if meta.get('high') is None else meta['high']
    left = '(' if meta.get('low_open') or meta.get('low') is None else '['
    right = ')' if meta.get('high_open') or meta.get('high') is None else ']'
    return f'{left}{low}, {high}{right}'


def build_configs(config_classes, values: dict, node: str, also=()) -> list:
    """A node's configs from its parameter values, checked as the node checks them at start-up:
    each class takes the values of its own fields (the others keep their defaults), and a name
    that no class has nor ``also`` lists (a typo) is refused rather than ignored; a name in
    ``also`` ending with ``.`` is a prefix (the middleware's ``qos_overrides.``). Raises
    :class:`ConfigError` naming the parameter."""
    configs = [cls(**{f.name: values[f.name] for f in dataclasses.fields(cls)
                      if f.name in values}) for cls in config_classes]
    known = {f.name for cls in config_classes for f in dataclasses.fields(cls)} | set(also)
    prefixes = tuple(name for name in also if name.endswith('.'))
    for name in values:
        if name not in known and not name.startswith(prefixes):
            raise ConfigError(name, f'unknown parameter for node {node!r}; known: '
                                    f'{", ".join(sorted(known - set(prefixes)))}')
    return configs


class ValidatedConfig:
    """Mixin for frozen dataclasses: checks every field on construction, then ``validate()``."""

    def __post_init__(self):
        for field in dataclasses.fields(self):
            object.__setattr__(self, field.name, check_field(field, getattr(self, field.name)))
        self.validate()

    def validate(self) -> None:
        """Cross-field checks; raise :class:`ConfigError` naming the parameter."""

    def replace(self, **changes):
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict:
        return {f.name: (list(v) if isinstance(v := getattr(self, f.name), tuple) else v)
                for f in dataclasses.fields(self)}

    @classmethod
    def field_doc(cls, name: str) -> str:
        return next(f for f in dataclasses.fields(cls) if f.name == name).metadata['doc']
