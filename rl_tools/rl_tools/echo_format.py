"""How ``topic echo`` and ``topic info`` print messages and endpoints. Pure: no node.

A batched ``MultiArray`` of the contract prints as a table: a title with the row axis and the
row count, the header values (``layout.data_offset`` of them, in front of the rows) on a line
of their own, named where the contract names them, then the field names and one line per row::

    transition: 48 rows
    header: n_states=16 n_actions=4 start=0
    state  action  next_state  probability  reward  terminal
        0       0           0     0.333333       0         0

Any other message (and any message with ``raw=True``) prints field by field.
"""
from __future__ import annotations

from rl_bag.qos import INFINITE_NS
from rl_msgs_py import contract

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


def format_fields(msg, indent: int = 0) -> str:
    """Every field of a message, nested messages indented, as ``ros2 topic echo`` does."""
    pad = '  ' * indent
    if not hasattr(msg, 'get_fields_and_field_types'):
        return f'{pad}{msg!r}'
    lines = []
    for field in msg.get_fields_and_field_types():
        value = getattr(msg, field)
        if hasattr(value, 'get_fields_and_field_types'):
            lines.append(f'{pad}{field}:')
            lines.append(format_fields(value, indent + 1))
        elif isinstance(value, (list, tuple)) and value and hasattr(
                value[0], 'get_fields_and_field_types'):
            lines.append(f'{pad}{field}:')
            for item in value:
                lines.append(f'{pad}- ' + format_fields(item, indent + 1).lstrip())
        else:
            text = list(value) if hasattr(value, 'typecode') else value
            if isinstance(text, bytes) and len(text) == 1:
                text = text[0]  # a ROS byte/octet field, such as DiagnosticStatus.level
            lines.append(f'{pad}{field}: {text!r}' if isinstance(text, str)
                         else f'{pad}{field}: {text}')
    return '\n'.join(lines)


def format_table(msg) -> str | None:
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
    numbered = len(names) != cols   # one axis label (q_table's 'action'): number the columns
    if numbered:
        names = [f'{dims[1].label}_{k}' for k in range(cols)]
    lines = [f'{dims[0].label}: {rows} row{"s" if rows != 1 else ""}']
    if offset:
        header = [format_number(v) for v in data[:offset]]
        known = HEADER_NAMES.get(dims[1].label)
        lines.append('header: ' + (' '.join(f'{n}={v}' for n, v in zip(known, header))
                                   if known and len(known) == offset else ' '.join(header)))
    body = [[format_number(v) for v in data[offset + r * cols:offset + (r + 1) * cols]]
            for r in range(rows)]
    if numbered:  # the rows are an axis too (q_table's states): number them
        names = [dims[0].label] + names
        body = [[str(r)] + row for r, row in enumerate(body)]
    widths = [max([len(n)] + [len(row[k]) for row in body]) for k, n in enumerate(names)]
    lines.append('  '.join(n.rjust(w) for n, w in zip(names, widths)))
    lines += ['  '.join(v.rjust(w) for v, w in zip(row, widths)) for row in body]
    return '\n'.join(lines)


def format_message(msg, raw: bool = False) -> str:
    table = None if raw else format_table(msg)
    return format_fields(msg) if table is None else table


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
