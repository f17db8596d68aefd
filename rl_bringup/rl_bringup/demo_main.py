"""The ``main()`` body the demos share: rclpy up (without its own SIGINT handler, so Ctrl-C
unwinds the launch like SIGTERM does), the demo run, and rclpy down whatever happens."""
from __future__ import annotations

import sys

import rclpy
from rclpy.signals import SignalHandlerOptions


def run_demo(run) -> int:
    """``run()``'s exit status; 130 after Ctrl-C (the launch has stopped every node)."""
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    try:
        return run()
    except KeyboardInterrupt:
        print('\ninterrupted; all node processes stopped', file=sys.stderr)
        return 130
    finally:
        rclpy.try_shutdown()
