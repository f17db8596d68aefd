"""The one ``main()`` body every node shares: init, build, spin, and always shut down cleanly."""
from __future__ import annotations

import signal
import sys

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from rl_msgs_py.config import ConfigError

# Exit status of a node refused at start-up for a bad parameter.
EXIT_BAD_PARAMETER = 2


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def run_node(node_factory, program: str, args=None) -> int:
    """Builds the node with ``node_factory()`` and spins it until Ctrl-C or shutdown.

    A :class:`ConfigError` at start-up prints one line naming the parameter and returns 2.
    """
    # rclpy's own SIGINT handler shuts the context down under a running callback, which then
    # fails mid-publish; a plain KeyboardInterrupt (SIGINT or SIGTERM) unwinds cleanly instead.
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGTERM, _interrupt)
    node = None
    try:
        node = node_factory()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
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
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
