"""How ``topic echo`` and ``topic info`` print messages and endpoints. Pure: no node.

A batched ``MultiArray`` of the contract prints as a table: a title with the row axis and the
row count, the header values (``layout.data_offset`` of them, in front of the rows) on a line
of their own, named where the contract names them, then the field names and one line per row::

    transition: 48 rows
    header: n_states=16 n_actions=4 start=0
    state  action  next_state  probability  reward  terminal
        0       0           0     0.333333       0         0

Any other message (and any message when the table is turned off, or a format option of
ros2cli's is given) prints as ``ros2 topic echo`` prints it: YAML, or one CSV line.
"""
from __future__ import annotations

import array
import sys
from dataclasses import dataclass

import numpy as np
import yaml
from rosidl_parser import definition

from rl_msgs_py import contract
from rl_runtime.qos_profiles import INFINITE_NS

DEFAULT_TRUNCATE_LENGTH = 128   # ros2cli's default for --truncate-length

# The names of the header values in front of the rows, by the field label of the rows.
HEADER_NAMES = {
    ','.join(contract.MODEL_FIELDS): contract.MODEL_HEADER_FIELDS,
    ','.join(contract.ACTION_FIELDS): contract.ACTION_HEADER_FIELDS,
    **{','.join(fields): contract.STREAM_HEADER_FIELDS
       for fields in (contract.state_fields(1), contract.REWARD_FIELDS,
                      *contract.STEP_INFO_FIELDS.values())},
}


def format_number(value) -> str:
    """Whole numbers without a fraction (ids, counts, flags), others as ``%g``."""
    if isinstance(value, float) and value.is_integer() and abs(value) < 2**53:
        return str(int(value))
    return f'{value:g}' if isinstance(value, float) else str(value)


@dataclass(frozen=True)
class EchoStyle:
    """How ``topic echo`` prints a message, from ros2cli's options: ``truncate_length``
    (None: ``--full-length``) cuts arrays, strings and bytes after that many elements with
    ``'...'``; ``no_arr`` / ``no_str`` print a summary in place of an array or string field;
    ``csv`` prints every field, recursively, on one comma-separated line; ``table`` (this
    tool's own) prints a batch of the contract as a table (see the module doc)."""
    truncate_length: int | None = DEFAULT_TRUNCATE_LENGTH
    no_arr: bool = False
    no_str: bool = False
    flow_style: bool = False
    csv: bool = False
    table: bool = True
    # Column label -> names to print instead (a run's rows named after its spaces, from its
    # description: codec.named_columns); filled in while echoing.
    column_names: dict | None = None


def select_field(msg, path: str | None):
    """The sub-field ``path`` (``'layout.dim'``) of ``msg``; the message itself for None.
    Raises ValueError naming the path when a field does not exist."""
    if path is None:
        return msg
    names = [name for name in path.split('.') if name]
    if not names:
        raise ValueError(f"invalid field value '{path}'")
    value = msg
    for name in names:
        if name not in getattr(value, 'get_fields_and_field_types', dict)():
            raise ValueError(f"invalid field '{path}': {type(value).__name__} has no "
                             f"field '{name}'")
        value = getattr(value, name)
    return value


def _is_message(value) -> bool:
    return hasattr(value, 'get_fields_and_field_types')


def _type_name(value_type) -> str:
    """An element type as ros2cli names it in an array summary."""
    if isinstance(value_type, definition.BasicType):
        return value_type.typename
    if isinstance(value_type, definition.AbstractString):
        return 'string'
    if isinstance(value_type, definition.AbstractWString):
        return 'wstring'
    if isinstance(value_type, definition.NamespacedType):
        return '/'.join(value_type.namespaced_name())
    return 'unknown'


def _array_summary(value, field_type) -> str:
    """``--no-arr``'s stand-in for an array field."""
    element = _type_name(field_type.value_type)
    if isinstance(field_type, definition.Array):
        return f'<array type: {element}[{field_type.size}]>'
    if isinstance(field_type, definition.BoundedSequence):
        return f'<sequence type: {element}[{field_type.maximum_size}], length: {len(value)}>'
    return f'<sequence type: {element}, length: {len(value)}>'


def _is_sequence(value) -> bool:
    return isinstance(value, (list, tuple, array.array, np.ndarray))


def _plain(value, style: EchoStyle, field_type=None):
    """A field value as YAML prints it (rosidl's conversion: bytes as characters, arrays as
    lists, messages as mappings in field order), truncated and summarised as ``style`` says."""
    limit = style.truncate_length
    if isinstance(value, bytes):
        text = ''.join(map(chr, value))
        return text[:limit] + '...' if limit is not None and len(text) > limit else text
    if isinstance(value, str):
        if style.no_str:
            return f'<string length: <{len(value)}>>'
        return value[:limit] + '...' if limit is not None and len(value) > limit else value
    if _is_sequence(value):
        if style.no_arr and isinstance(field_type, definition.AbstractNestedType):
            return _array_summary(value, field_type)
        items = [_plain(v, style) for v in list(value)[:limit]]
        if limit is not None and len(value) > limit:
            items.append('...')
        return items
    if isinstance(value, np.generic):
        return value.item()
    if _is_message(value):
        return message_to_dict(value, style)
    return value


def message_to_dict(msg, style: EchoStyle) -> dict:
    """Every field of ``msg``, in the order of its definition."""
    return {name: _plain(getattr(msg, name), style, field_type)
            for name, field_type in zip(msg.get_fields_and_field_types(), msg.SLOT_TYPES)}


def message_to_yaml(msg, style: EchoStyle) -> str:
    """``msg`` as ``ros2 topic echo`` prints it: block-style YAML, fields in order."""
    return yaml.dump(message_to_dict(msg, style), allow_unicode=True, width=sys.maxsize,
                     sort_keys=False, default_flow_style=style.flow_style)


def message_to_csv(msg, style: EchoStyle) -> str:
    """``msg`` as ``ros2 topic echo --csv`` prints it: every value, recursively, in field
    order, separated by commas."""
    def text(value, field_type=None) -> str:
        limit = style.truncate_length
        if _is_sequence(value):
            if style.no_arr and isinstance(field_type, definition.AbstractNestedType):
                return _array_summary(value, field_type)
            items = [text(v) for v in list(value)[:limit]]
            if limit is not None and len(value) > limit:
                items.append('...')
            return ','.join(items)
        if _is_message(value):
            return message_to_csv(value, style)
        if isinstance(value, str) and style.no_str:
            return f'<string length: <{len(value)}>>'
        if isinstance(value, (str, bytes)) and limit is not None and len(value) > limit:
            value = value[:limit] + ('...' if isinstance(value, str) else b'...')
        return str(value)

    return ','.join(text(getattr(msg, name), field_type) for name, field_type in
                    zip(msg.get_fields_and_field_types(), msg.SLOT_TYPES))


def _header_names(label: str):
    """The names of the header values in front of rows with these field names."""
    known = HEADER_NAMES.get(label)
    fields = label.split(',')
    if known is None and tuple(fields[:3]) == contract.HEADER_FIELDS and len(fields) > 3:
        if fields[3].startswith('action_'):
            return contract.ACTION_HEADER_FIELDS
        if fields[3].startswith('observation_'):
            return contract.STREAM_HEADER_FIELDS
    return known


def format_table(msg, column_names: dict | None = None) -> str | None:
    """A 2-D dense MultiArray as a table (see the module doc); None for anything else."""
    dims = getattr(getattr(msg, 'layout', None), 'dim', None)
    if dims is None or len(dims) != 2:
        return None
    rows, cols = dims[0].size, dims[1].size
    offset = msg.layout.data_offset
    data = list(msg.data)
    if len(data) != offset + rows * cols or dims[1].stride != cols \
            or dims[0].stride != rows * cols:
        return None
    names = dims[1].label.split(',')
    renamed = (column_names or {}).get(dims[1].label)
    if renamed is not None and len(renamed) == len(names):
        names = list(renamed)
    numbered = len(names) != cols   # one axis label (q_table's 'action'): number the columns
    if numbered:
        names = [f'{dims[1].label}_{k}' for k in range(cols)]
    lines = [f'{dims[0].label}: {rows} row{"s" if rows != 1 else ""}']
    if offset:
        header = [format_number(v) for v in data[:offset]]
        known = _header_names(dims[1].label)
        if known == contract.MODEL_HEADER_FIELDS and offset == len(contract.MODEL_V2_HEADER_FIELDS):
            known = contract.MODEL_V2_HEADER_FIELDS     # a v2 model (an old bag)
        named = len(known) if known and len(known) <= offset else 0
        # Past the named values, a model's start distribution: (state, probability) pairs.
        rest = ' '.join(f'{s}:{p}' for s, p in zip(header[named::2], header[named + 1::2])) \
            if known == contract.MODEL_HEADER_FIELDS else ' '.join(header[named:])
        lines.append('header: ' + ' '.join(
            [f'{n}={v}' for n, v in zip(known or (), header[:named])] + ([rest] if rest else [])))
    body = [[format_number(v) for v in data[offset + r * cols:offset + (r + 1) * cols]]
            for r in range(rows)]
    if numbered:  # the rows are an axis too (q_table's states): number them
        names = [dims[0].label] + names
        body = [[str(r)] + row for r, row in enumerate(body)]
    widths = [max([len(n)] + [len(row[k]) for row in body]) for k, n in enumerate(names)]
    lines.append('  '.join(n.rjust(w) for n, w in zip(names, widths)))
    lines += ['  '.join(v.rjust(w) for v, w in zip(row, widths)) for row in body]
    return '\n'.join(lines)


def format_message(msg, style: EchoStyle = EchoStyle()) -> str:
    """One message (or a selected field of one) as ``topic echo`` prints it, without the
    ``---`` that follows."""
    if not _is_message(msg):
        return str(msg)   # a selected field that is no message: as ros2cli prints it
    if style.csv:
        return message_to_csv(msg, style)
    table = format_table(msg, style.column_names) if style.table else None
    return message_to_yaml(msg, style).rstrip('\n') if table is None else table


def _duration(nanoseconds: int) -> str:
    if nanoseconds >= INFINITE_NS:
        return 'Infinite'
    # rmw's 0 is "unspecified": the middleware's default (infinite for these three).
    return 'Unspecified' if nanoseconds == 0 else f'{nanoseconds} nanoseconds'


def format_endpoint(info) -> str:
    """One publisher or subscription (an rclpy ``TopicEndpointInfo``) as ``ros2 topic info -v``
    prints it, without the GID."""
    qos = info.qos_profile
    return '\n'.join([
        f'Node name: {info.node_name}',
        f'Node namespace: {info.node_namespace}',
        f'Topic type: {info.topic_type}',
        f'Topic type hash: {info.topic_type_hash}',
        f'Endpoint type: {info.endpoint_type.name}',
        'QoS profile:',
        f'  Reliability: {qos.reliability.name}',
        f'  History (Depth): {qos.history.name} ({qos.depth})',
        f'  Durability: {qos.durability.name}',
        f'  Lifespan: {_duration(qos.lifespan.nanoseconds)}',
        f'  Deadline: {_duration(qos.deadline.nanoseconds)}',
        f'  Liveliness: {qos.liveliness.name}',
        f'  Liveliness lease duration: {_duration(qos.liveliness_lease_duration.nanoseconds)}',
    ])
