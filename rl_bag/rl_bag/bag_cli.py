"""The one command-line layer of the bag nodes: ros2 bag-like options onto their typed config.

Each tool lists its options as :class:`Option` rows naming a field of its config
(``RecorderConfig``, ``PlayerConfig``); the argparse option takes its type and help text from
that field, and the values given become typed ``parameter_overrides`` of the node (rclpy
``Parameter`` objects, no ``-p name:=value`` strings), validated field by field at once. The
node then declares its config as usual, so one config comes from one place whether the node was
started with options, with ``--ros-args -p`` (launchers, tests) or both; an option given on the
command line wins over a ``-p`` of the same parameter.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
from dataclasses import dataclass

from rclpy.parameter import Parameter

from rl_bag.discovery import use_fast_announcements
from rl_core.config import ConfigError, check_field, type_name
from rl_runtime.node_main import EXIT_BAD_PARAMETER, describe_configs, run_node

_TYPES = {'int': int, 'float': float, 'str': str}


@dataclass(frozen=True)
class Option:
    field: str                       # the config field the option sets
    flags: tuple[str, ...] = ()      # () for a positional argument
    metavar: str | None = None


def split_ros_args(argv: list[str]) -> tuple[list[str], list[str]]:
    """(the tool's own arguments, ``--ros-args ...`` and everything after it)."""
    cut = argv.index('--ros-args') if '--ros-args' in argv else len(argv)
    return argv[:cut], argv[cut:]


def build_parser(config_cls, options, prog: str, description: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=prog, description=description, formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog='Every option is also a ROS parameter: --ros-args -p NAME:=VALUE sets it (and\n'
               'the others), an option given here wins.\n\n'
               + describe_configs(prog, lambda values: [config_cls], {}))
    fields = {f.name: f for f in dataclasses.fields(config_cls)}
    for option in options:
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
        if option.metavar:
            kwargs['metavar'] = option.metavar
        if option.flags:
            parser.add_argument(*option.flags, dest=option.field, **kwargs)
        else:
            parser.add_argument(option.field, nargs=kwargs.pop('nargs', '?'), **kwargs)
    return parser


def parse_overrides(config_cls, options, argv: list[str], prog: str,
                    description: str = '') -> tuple[dict, list[str]]:
    """The typed values of the options given (checked against their fields) and the ROS
    arguments. Raises :class:`ConfigError` naming the parameter of a bad value."""
    own, ros = split_ros_args(argv)
    args = build_parser(config_cls, options, prog, description).parse_args(own)
    fields = {f.name: f for f in dataclasses.fields(config_cls)}
    overrides = {}
    for option in options:
        value = getattr(args, option.field)
        if value is None or value == []:
            continue   # not given: the parameter (or its default) decides
        overrides[option.field] = check_field(fields[option.field], value)
    return overrides, ros


def parameter_overrides(overrides: dict) -> list[Parameter]:
    """rclpy's typed overrides for a node's constructor (tuples as lists)."""
    return [Parameter(name, value=list(v) if isinstance(v, tuple) else v)
            for name, v in overrides.items()]


def run_bag_node(node_cls, program: str, config_cls, options, description: str,
                 args=None) -> int:
    """``main()`` of a bag node: options to overrides, then :func:`rl_runtime.node_main.run_node`
    building ``node_cls(overrides)``."""
    argv = sys.argv[1:] if args is None else list(args)
    try:
        overrides, ros_args = parse_overrides(config_cls, options, argv, program, description)
    except ConfigError as exc:
        print(f'{program}: {exc}', file=sys.stderr, flush=True)
        return EXIT_BAD_PARAMETER
    use_fast_announcements()   # before rclpy.init creates the participant
    return run_node(lambda: node_cls(overrides), program, [sys.argv[0], *ros_args])
