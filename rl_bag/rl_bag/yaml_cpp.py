"""A tiny block-style YAML emitter that lays text out the way yaml-cpp's emitter does.

rosbag2 serialises its metadata (metadata.yaml, the ``rosbag2`` MCAP metadata record, the
``offered_qos_profiles`` channel metadata) with yaml-cpp; matching its layout keeps our bags
indistinguishable from ``ros2 bag record`` output. Nodes are dicts (insertion order kept),
lists, str, bool, int and None.
"""
from __future__ import annotations

import re

_PLAIN = re.compile(r'[A-Za-z0-9_./][A-Za-z0-9_./+\-]*')
_NUMBER_LIKE = re.compile(r'[-+]?(\.?[0-9][0-9_.eE+\-]*|\.inf|\.nan)', re.IGNORECASE)
_RESERVED = {'~', 'null', 'true', 'false', 'yes', 'no', 'on', 'off', 'y', 'n'}
_ESCAPES = {'"': '\\"', '\\': '\\\\', '\n': '\\n', '\t': '\\t', '\r': '\\r', '\0': '\\0'}


def scalar(value) -> str:
    if value is None:
        return '~'
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    text = str(value)
    if _PLAIN.fullmatch(text) and text.lower() not in _RESERVED \
            and not _NUMBER_LIKE.fullmatch(text):
        return text
    out = ''.join(_ESCAPES.get(c, c if c >= ' ' else f'\\x{ord(c):02x}') for c in text)
    return f'"{out}"'


def _is_block(value) -> bool:
    return isinstance(value, (dict, list)) and len(value) > 0


def _empty(value) -> str:
    return '{}' if isinstance(value, dict) else '[]'


def _emit_map(node: dict, indent: int, lines: list[str], first_prefix: str | None = None):
    for i, (key, value) in enumerate(node.items()):
        lead = first_prefix if (i == 0 and first_prefix is not None) else ' ' * indent
        if _is_block(value):
            lines.append(f'{lead}{key}:')
            if isinstance(value, dict):
                _emit_map(value, indent + 2, lines)
            else:
                _emit_seq(value, indent + 2, lines)
        elif isinstance(value, (dict, list)):
            lines.append(f'{lead}{key}: {_empty(value)}')
        else:
            lines.append(f'{lead}{key}: {scalar(value)}')


def _emit_seq(node: list, indent: int, lines: list[str]):
    for value in node:
        prefix = ' ' * indent + '- '
        if isinstance(value, dict) and value:
            _emit_map(value, indent + 2, lines, first_prefix=prefix)
        elif isinstance(value, list) and value:
            lines.append(prefix.rstrip())
            _emit_seq(value, indent + 2, lines)
        elif isinstance(value, (dict, list)):
            lines.append(prefix + _empty(value))
        else:
            lines.append(prefix + scalar(value))


def dump(node) -> str:
    """Like ``YAML::Dump``: no trailing newline."""
    lines: list[str] = []
    if isinstance(node, dict) and node:
        _emit_map(node, 0, lines)
    elif isinstance(node, list) and node:
        _emit_seq(node, 0, lines)
    elif isinstance(node, (dict, list)):
        lines.append(_empty(node))
    else:
        lines.append(scalar(node))
    return '\n'.join(lines)
