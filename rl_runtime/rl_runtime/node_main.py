"""The one ``main()`` body every node shares: init, build, spin (``hot_path.spin``: lock-step
subscriptions drained as bytes, everything else through the executor), and always shut down
cleanly, on Ctrl-C, SIGTERM or SIGHUP alike."""
from __future__ import annotations

import contextlib
import dataclasses
import os
import signal
import sys
import time

import yaml

import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from rl_core.config import ConfigError, check_field, type_name
from rl_runtime import hot_path
from rl_runtime.launching import node_parameters
from rl_runtime.ros_params import default_value, describe_field

# Exit status of a node refused at start-up for a bad parameter.
EXIT_BAD_PARAMETER = 2

# What `timeout`, CI, systemd and a closed terminal send, besides Ctrl-C.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def install_stop_signals() -> None:
    """Every stop signal unwinds like Ctrl-C, also in a process started with SIGINT ignored
    (a background job of a shell without job control inherits SIG_IGN, which Python keeps)."""
    for sig in STOP_SIGNALS:
        signal.signal(sig, _interrupt)


@contextlib.contextmanager
def stop_deferred():
    """A first stop signal within the block is held until it ends, then raised as
    KeyboardInterrupt (unless the block raised): a node interrupted half-built could not be
    closed (a recorder's bag would lose its summary and metadata.yaml), so the block builds
    it and assigns it. A second signal interrupts at once."""
    held = []

    def hold(signum, frame):
        if held:
            raise KeyboardInterrupt
        held.append(signum)
    for sig in STOP_SIGNALS:
        signal.signal(sig, hold)
    try:
        yield
    finally:
        install_stop_signals()
    if held:   # (one after the handlers are back interrupts by itself)
        raise KeyboardInterrupt


def run_node(node_factory, program: str, args=None, parameter_configs=None) -> int:
    """Builds the node with ``node_factory()`` and spins it until Ctrl-C or shutdown.

    A :class:`ConfigError` at start-up prints one line naming the parameter and returns 2.
    ``--help`` (before ``--ros-args``) prints the parameters of the configs
    ``parameter_configs(values)`` names for the command line's parameter values and returns 0,
    before ROS is initialised: no node, no socket, nothing joins a running graph.
    """
    argv = sys.argv if args is None else args
    if wants_help(argv):
        try:
            print(describe_configs(program, parameter_configs or (lambda values: []),
                                   command_line_parameters(argv, program)), flush=True)
        except BrokenPipeError:   # its reader has gone (``--help | head``): nothing is wrong
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (ConfigError, OSError, yaml.YAMLError) as exc:
            print(f'{program}: {exc}', file=sys.stderr, flush=True)
            return EXIT_BAD_PARAMETER
        return 0
    # rclpy's own SIGINT handler shuts the context down under a running callback, which then
    # fails mid-publish; a plain KeyboardInterrupt (SIGINT or SIGTERM) unwinds cleanly instead.
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    install_stop_signals()
    node = None
    try:
        with stop_deferred():
            node = node_factory()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        hot_path.spin(node, executor)
    except ConfigError as exc:
        print(f'{program}: {exc}', file=sys.stderr, flush=True)
        return EXIT_BAD_PARAMETER
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            close = getattr(node, 'close', None)
            if close is not None:
                close()
            flush_publishers(node)
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def wants_help(argv) -> bool:
    """``-h`` / ``--help`` before ``--ros-args`` (after it, arguments belong to ROS)."""
    argv = list(argv[1:])
    if '--ros-args' in argv:
        argv = argv[:argv.index('--ros-args')]
    return '-h' in argv or '--help' in argv


def command_line_parameters(argv, node_name: str) -> dict:
    """The parameter values ``--ros-args`` gives: ``--params-file FILE`` (its entries for
    ``node_name``) and ``-p NAME:=VALUE`` (the value read as YAML, as rcl reads it), later ones
    winning. Read without ROS, for ``--help``."""
    values, in_ros_args = {}, False
    words = iter(argv[1:])
    for word in words:
        if word == '--ros-args':
            in_ros_args = True
        elif word == '--':
            in_ros_args = False
        elif in_ros_args and word in ('-p', '--param'):
            name, assigns, text = next(words, '').partition(':=')
            if assigns:
                values[name] = yaml.safe_load(text)
        elif in_ros_args and word == '--params-file':
            values.update(node_parameters(next(words, ''), node_name))
    return values


def chosen(values: dict, config_cls, name: str):
    """The value of parameter ``name`` of ``config_cls`` the command line chose (checked: a bad
    one raises :class:`ConfigError`), else its default; what picks a node's further configs."""
    field = next(f for f in dataclasses.fields(config_cls) if f.name == name)
    return check_field(field, values.get(name, default_value(field)))


_KINDS = {'tuple[str, ...]': 'list[str]', 'tuple[float, ...]': 'list[float]'}


def describe_configs(program: str, parameter_configs, values: dict) -> str:
    """Every parameter of the node's configs with its type, value and description: what
    ``ros2 param describe`` shows. The values are the ones the command line sets
    (``--help --ros-args -p algorithm:=ucb1`` lists that algorithm's parameters), checked
    one by one: a bad one raises :class:`ConfigError` naming it."""
    lines = [f'usage: {program} [-h] [--ros-args [-p NAME:=VALUE]... [--params-file FILE] '
             f'[-r __ns:=NAMESPACE]]', '',
             f'{program} parameters (--ros-args -p NAME:=VALUE, or --params-file FILE):']
    fields = [f for config_cls in parameter_configs(values)
              for f in dataclasses.fields(config_cls)]
    for field in sorted(fields, key=lambda f: f.name):
        value = (check_field(field, values[field.name]) if field.name in values
                 else default_value(field))
        value = list(value) if isinstance(value, tuple) else value
        kind = _KINDS.get(type_name(field), type_name(field))
        lines.append(f'  {field.name} ({kind}) = {value!r}')
        lines.append(f'      {describe_field(field)}')
    return '\n'.join(lines)


def flush_publishers(node, timeout: float = 1.0, publishers=None) -> None:
    """Gives reliable subscribers (a recorder that lags under load, a monitor) up to
    ``timeout`` seconds in all to acknowledge what this node published last on ``publishers``
    (default: all of the node's), so stopping a node does not take its final messages with
    it."""
    deadline = time.monotonic() + timeout
    for publisher in list(node.publishers if publishers is None else publishers):
        left = deadline - time.monotonic()
        if left <= 0:
            return
        try:
            publisher.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
        except Exception:  # noqa: BLE001 - the context may already be shut down
            return
