"""The one ``main()`` body every node shares: init, build, spin (``hot_path.spin``: lock-step
subscriptions drained as bytes, everything else through the executor), and always shut down
cleanly, on Ctrl-C, SIGTERM or SIGHUP alike."""
from __future__ import annotations

import signal
import sys
import time

import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from rl_core.config import ConfigError
from rl_runtime import hot_path

# Exit status of a node refused at start-up for a bad parameter.
EXIT_BAD_PARAMETER = 2


# Parameters every rclpy node declares itself (not ours to describe).
ROS_OWN_PARAMETERS = ('use_sim_time', 'start_type_description_service')

# What `timeout`, CI, systemd and a closed terminal send, besides Ctrl-C.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def install_stop_signals() -> None:
    """Every stop signal unwinds like Ctrl-C, also in a process started with SIGINT ignored
    (a background job of a shell without job control inherits SIG_IGN, which Python keeps)."""
    for sig in STOP_SIGNALS:
        signal.signal(sig, _interrupt)


def run_node(node_factory, program: str, args=None) -> int:
    """Builds the node with ``node_factory()`` and spins it until Ctrl-C or shutdown.

    A :class:`ConfigError` at start-up prints one line naming the parameter and returns 2;
    ``--help`` (before ``--ros-args``) prints the node's parameters and returns 0.
    """
    # rclpy's own SIGINT handler shuts the context down under a running callback, which then
    # fails mid-publish; a plain KeyboardInterrupt (SIGINT or SIGTERM) unwinds cleanly instead.
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    install_stop_signals()
    node = None
    try:
        node = node_factory()
        if wants_help(sys.argv if args is None else args):
            print(describe_parameters(node, program))
            return 0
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


def describe_parameters(node, program: str) -> str:
    """Every declared parameter with its type, value and descriptor: what ``ros2 param
    describe`` shows, for machines without ros2cli. The values are the ones this command line
    sets (``--help --ros-args -p algorithm:=ucb1`` lists that algorithm's parameters)."""
    lines = [f'{program} parameters (--ros-args -p NAME:=VALUE, or --params-file FILE):']
    parameters = node._parameters  # noqa: SLF001 - rclpy offers no public listing
    for name in sorted(parameters):
        if name in ROS_OWN_PARAMETERS:
            continue
        value = parameters[name].value     # None: declared without a value (dynamic type)
        descriptor = node.describe_parameter(name)   # its description names the range
        kind = type(value).__name__ if value is not None else 'dynamic'
        lines.append(f'  {name} ({kind}) = {value!r}')
        if descriptor.description:
            lines.append(f'      {descriptor.description}')
    return '\n'.join(lines)


def flush_publishers(node, timeout: float = 1.0) -> None:
    """Gives reliable subscribers (a recorder that lags under load, a monitor) up to
    ``timeout`` seconds in all to acknowledge what this node published last, so stopping a node
    does not take its final messages with it."""
    deadline = time.monotonic() + timeout
    for publisher in list(node.publishers):
        left = deadline - time.monotonic()
        if left <= 0:
            return
        try:
            publisher.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
        except Exception:  # noqa: BLE001 - the context may already be shut down
            return
