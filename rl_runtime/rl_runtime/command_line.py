"""What every command line of the workspace shares: a parser that refuses what it does not
know, naming what it does (no ``parse_known_args``), the split at ``--ros-args``, and a node's
options straight into its typed config.

A node with options (the recorder, the player) lists them as :class:`Option` rows naming a
field of its config; the argparse option takes its type, choices and help text from that field,
and the values given become typed ``parameter_overrides`` of the node (rclpy ``Parameter``
objects, no ``-p name:=value`` strings), checked field by field at once. The node then declares
its config as usual, so one config comes from one place whether the node was started with
options, with ``--ros-args -p`` (launchers, tests) or both; an option given on the command line
wins over a ``-p`` of the same parameter.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
from dataclasses import dataclass

from rclpy.parameter import Parameter

from rl_core.config import ConfigError, check_field, type_name
from rl_core.strict_parser import StrictParser
from rl_runtime.node_main import EXIT_BAD_PARAMETER, describe_configs, run_node


def split_ros_args(argv: list[str]) -> tuple[list[str], list[str]]:
    """(the tool's own arguments, ``--ros-args ...`` and everything after it)."""
    cut = argv.index('--ros-args') if '--ros-args' in argv else len(argv)
    return argv[:cut], argv[cut:]


_TYPES = {'int': int, 'float': float, 'str': str}


@dataclass(frozen=True)
class Option:
    field: str                       # the config field the option sets
    flags: tuple[str, ...] = ()      # () for a positional argument
    metavar: str | None = None
    const: object = None             # the value of the flag given alone (``--clock``)


def _dest(index: int) -> str:
    return f'option_{index}'


def build_parser(config_cls, options, prog: str, description: str) -> StrictParser:
    """The parser of ``options`` (several rows may set one field: a positional and a flag)."""
    parser = StrictParser(
        prog=prog, description=description, formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog='Every option is also a ROS parameter: --ros-args -p NAME:=VALUE sets it (and\n'
               'the others), an option given here wins.\n\n'
               + describe_configs(prog, lambda values: [config_cls], {}))
    fields = {f.name: f for f in dataclasses.fields(config_cls)}
    for index, option in enumerate(options):
        field = fields[option.field]
        kind = type_name(field)
        kwargs = {'help': field.metadata['doc'], 'default': None}
        if kind == 'bool':
            kwargs['action'] = 'store_true'
        elif kind == 'tuple[str, ...]':
            kwargs['nargs'] = '*' if not option.flags else '+'
        else:
            kwargs['type'] = _TYPES[kind]
            if field.metadata.get('choices'):
                kwargs['choices'] = field.metadata['choices']
            if option.const is not None:
                kwargs.update(nargs='?', const=option.const)
        if kind != 'bool' and not field.metadata.get('choices'):
            kwargs['metavar'] = option.metavar or (option.field.upper() if option.flags
                                                   else option.field)
        if option.flags:
            parser.add_argument(*option.flags, dest=_dest(index), **kwargs)
        else:
            parser.add_argument(_dest(index), nargs=kwargs.pop('nargs', '?'), **kwargs)
    return parser


def parse_overrides(config_cls, options, argv: list[str], prog: str, description: str = '',
                    parser: StrictParser | None = None) -> tuple[dict, list[str], object]:
    """The typed values of the options given (checked against their fields), the ROS
    arguments and argparse's namespace (for flags of the parser's own). Rows of one list field
    add up. Raises :class:`ConfigError` naming the parameter of a bad value."""
    own, ros = split_ros_args(argv)
    parser = parser or build_parser(config_cls, options, prog, description)
    args = parser.parse_args(own)
    fields = {f.name: f for f in dataclasses.fields(config_cls)}
    given: dict[str, object] = {}
    for index, option in enumerate(options):
        value = getattr(args, _dest(index))
        if value is None or value == []:
            continue   # not given: the parameter (or its default) decides
        if isinstance(value, list):
            value = [*given.get(option.field, []), *value]
        given[option.field] = value
    overrides = {name: check_field(fields[name], value) for name, value in given.items()}
    return overrides, ros, args


def parameter_overrides(overrides: dict) -> list[Parameter]:
    """rclpy's typed overrides for a node's constructor (tuples as lists)."""
    return [Parameter(name, value=list(v) if isinstance(v, tuple) else v)
            for name, v in overrides.items()]


def run_with_overrides(node_factory, program: str, overrides: dict, ros_args: list[str],
                       config_cls) -> int:
    """:func:`rl_runtime.node_main.run_node` building ``node_factory(overrides)``."""
    return run_node(lambda: node_factory(overrides), program, [sys.argv[0], *ros_args],
                    lambda values: [config_cls])


def refused(program: str, exc: ConfigError) -> int:
    print(f'{program}: {exc}', file=sys.stderr, flush=True)
    return EXIT_BAD_PARAMETER
