"""Message definitions and type hashes found through the ament index, as rosbag2 stores them.

rosbag2 (Jazzy) puts into every MCAP schema the *full text* of a type: the type's own ``.msg``
file, then each dependency not seen before, depth first, each after a line of 80 ``=`` and
``MSG: pkg/Type``. Dependencies of one file are visited in sorted order of their names as
written (``Header`` in ``std_msgs`` becomes ``std_msgs/Header``). This module rebuilds exactly
that text from the ``.msg`` files of the installed packages, found through the ament index
(``ament_index_python``), so readers that decode from the schema alone (Foxglove, rosbags,
mcap_ros2) understand our bags. Pure: no rclpy.
"""
from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

from ament_index_python.packages import PackageNotFoundError, get_package_share_path


SEPARATOR = '=' * 80 + '\n'
MAX_DEPTH = 50

# The same patterns rosbag2's LocalMessageDefinitionSource uses (ECMAScript regex, no multiline:
# ``^`` is the start of the text only, so every later field must follow a newline).
_PACKAGE_TYPENAME = re.compile(r'^([a-zA-Z0-9_]+)/(?:msg/|srv/)?([a-zA-Z0-9_]+)$')
_MSG_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+', re.ASCII)
_IDL_INCLUDE = re.compile(r'(?:^|\n)#include\s+(?:"|<)([a-zA-Z0-9_/]+)\.idl(?:"|>)', re.ASCII)
# rosbag2's list; note that it lacks wstring, so a wstring field counts as a (missing) type.
_PRIMITIVES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string'))

ENCODING_MSG = 'ros2msg'
ENCODING_IDL = 'ros2idl'
ENCODING_UNKNOWN = 'unknown'


class DefinitionNotFound(LookupError):
    """No ``.msg`` (or ``.idl``) file for a type in any prefix of the ament index."""


@dataclass(frozen=True)
class MessageDefinition:
    type_name: str       # e.g. std_msgs/msg/String
    encoding: str        # ros2msg, ros2idl or unknown
    text: str            # the full text stored as the MCAP schema data


def share_directory(package: str) -> Path | None:
    """``<prefix>/share/<package>`` of the package in the ament index, None when not there."""
    try:
        return get_package_share_path(package, print_warning=False)
    except (PackageNotFoundError, ValueError, OSError):
        return None


def split_type_name(type_name: str) -> tuple[str, str]:
    """``('std_msgs', 'String')`` for ``std_msgs/msg/String`` or ``std_msgs/String``."""
    match = _PACKAGE_TYPENAME.match(type_name)
    if match is None:
        raise ValueError(f'not a message type name: {type_name!r}')
    return match.group(1), match.group(2)


def msg_dependencies(text: str, package: str) -> list[str]:
    """Non-primitive field types of a ``.msg`` text, qualified, sorted like a std::set."""
    deps = set()
    for match in _MSG_FIELD_TYPE.finditer(text):
        name = match.group(1)
        if name in _PRIMITIVES:
            continue
        deps.add(name if '/' in name else f'{package}/{name}')
    return sorted(deps)


def idl_dependencies(text: str) -> list[str]:
    return sorted({m.group(1) for m in _IDL_INCLUDE.finditer(text)})


class DefinitionSource:
    """Builds (and caches) full definition texts from the installed interface files."""

    def __init__(self):
        self._files: dict[tuple[str, str], tuple[str, list[str]]] = {}
        self._cache: dict[str, MessageDefinition] = {}

    def _load(self, type_name: str, extension: str) -> tuple[str, list[str]]:
        key = (type_name, extension)
        if key not in self._files:
            package, name = split_type_name(type_name)
            share = share_directory(package)
            path = None if share is None else share / 'msg' / f'{name}{extension}'
            if path is None or not path.is_file():
                raise DefinitionNotFound(type_name)
            # Read bytes and decode so that line endings stay exactly as in the file.
            text = path.read_bytes().decode('utf-8')
            deps = (msg_dependencies(text, package) if extension == '.msg'
                    else idl_dependencies(text))
            self._files[key] = (text, deps)
        return self._files[key]

    def _full_text(self, root: str, extension: str, kind: str) -> str:
        seen: set[str] = set()

        def append(type_name: str, depth: int) -> str:
            if depth <= 0:
                raise RecursionError(f'definition of {root} nests deeper than {MAX_DEPTH}')
            text, deps = self._load(type_name, extension)
            for dep in deps:
                if dep not in seen:
                    seen.add(dep)
                    text += '\n' + SEPARATOR + f'{kind}: {dep}\n' + append(dep, depth - 1)
            return text

        return append(root, MAX_DEPTH)

    def get(self, type_name: str) -> MessageDefinition:
        """The full text of a type; encoding ``unknown`` and empty text when not found."""
        if type_name not in self._cache:
            try:
                definition = MessageDefinition(
                    type_name, ENCODING_MSG, self._full_text(type_name, '.msg', 'MSG'))
            except DefinitionNotFound:
                try:
                    text = self._full_text(type_name, '.idl', 'IDL')
                    definition = MessageDefinition(
                        type_name, ENCODING_IDL, SEPARATOR + f'IDL: {type_name}\n' + text)
                except (DefinitionNotFound, ValueError):
                    definition = MessageDefinition(type_name, ENCODING_UNKNOWN, '')
            except ValueError:
                definition = MessageDefinition(type_name, ENCODING_UNKNOWN, '')
            self._cache[type_name] = definition
        return self._cache[type_name]

    def type_hash(self, type_name: str) -> str:
        """The RIHS01 hash of a type from the ``.json`` type description the build installed,
        or ``''`` when there is none (rosbag2 then stores an empty ``topic_type_hash``)."""
        try:
            package, name = split_type_name(type_name)
        except ValueError:
            return ''
        share = share_directory(package)
        path = None if share is None else share / 'msg' / f'{name}.json'
        if path is None or not path.is_file():
            return ''
        try:
            hashes = json.loads(path.read_text(encoding='utf-8')).get('type_hashes', [])
        except (OSError, ValueError):
            return ''
        wanted = f'{package}/msg/{name}'
        return next((h.get('hash_string', '') for h in hashes
                     if h.get('type_name') == wanted), '')
