"""A message filled from YAML values, as ``ros2 topic pub TOPIC TYPE 'data: 1'`` fills it. Pure:
no node.

Keys are field names (nested messages as mappings, sequences of messages as lists of
mappings); an unknown field, or a value of the wrong kind, is refused with a ValueError naming
the field. Integers are taken for floating-point fields, as YAML writes ``1`` for ``1.0``, and
for byte fields (rclpy's one-byte ``bytes``).
"""
from __future__ import annotations

import importlib

import yaml
from rosidl_parser import definition

FLOATS = ('float', 'double', 'long double')
INTEGER_RANGES = {**{f'int{b}': (-2 ** (b - 1), 2 ** (b - 1) - 1) for b in (8, 16, 32, 64)},
                  **{f'uint{b}': (0, 2 ** b - 1) for b in (8, 16, 32, 64)},
                  'byte': (0, 255), 'octet': (0, 255), 'char': (0, 255)}


def parse_values(text: str) -> dict:
    """The YAML mapping of a pub command line (``''`` and ``'{}'``: no values)."""
    values = yaml.safe_load(text) if text.strip() else {}
    if values is None:
        values = {}
    if not isinstance(values, dict):
        raise ValueError(f'the values must be a YAML mapping, got {text!r}')
    return values


def _message_class(value_type: definition.NamespacedType):
    *package, name = value_type.namespaced_name()
    return getattr(importlib.import_module('.'.join(package)), name)


def _convert(value, value_type, where: str):
    if isinstance(value_type, definition.NamespacedType):
        if not isinstance(value, dict):
            raise ValueError(f'{where}: expected a mapping of fields, got {value!r}')
        return fill_message(_message_class(value_type)(), value, where + '.')
    if isinstance(value_type, definition.AbstractNestedType):
        if not isinstance(value, list):
            raise ValueError(f'{where}: expected a list, got {value!r}')
        return [_convert(v, value_type.value_type, f'{where}[{i}]')
                for i, v in enumerate(value)]
    if isinstance(value_type, (definition.AbstractString, definition.AbstractWString)):
        if not isinstance(value, str):
            raise ValueError(f'{where}: expected a string, got {value!r}')
        return value
    kind = value_type.typename
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    if kind == 'boolean':
        if not isinstance(value, bool):
            raise ValueError(f'{where}: expected true or false, got {value!r}')
        return value
    if kind in FLOATS:
        if not number:
            raise ValueError(f'{where}: expected a number, got {value!r}')
        return float(value)
    low, high = INTEGER_RANGES[kind]
    if not (number and isinstance(value, int) and low <= value <= high):
        raise ValueError(f'{where}: expected an integer in [{low}, {high}] ({kind}), got '
                         f'{value!r}')
    return bytes([value]) if kind in ('byte', 'octet') else value


def fill_message(msg, values: dict, prefix: str = ''):
    """``msg`` with ``values`` set, field by field; returns ``msg``."""
    types = dict(zip(msg.get_fields_and_field_types(), msg.SLOT_TYPES))
    for name, value in values.items():
        where = prefix + str(name)
        if name not in types:
            raise ValueError(f"{where}: {type(msg).__name__} has no field '{name}' (fields: "
                             f"{', '.join(types)})")
        setattr(msg, name, _convert(value, types[name], where))
    return msg
