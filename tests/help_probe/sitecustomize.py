"""Loaded at start-up by every Python process test_help.py runs (it leads PYTHONPATH): writes
to $RL_HELP_PROBE what would make the process a part of a ROS graph or a server, so the test can
tell that ``--help`` did none of it.

* A ROS context's ``init`` (what ``rclpy.init`` calls; without it there is no DDS participant,
  no node, no discovery traffic): recorded, and the process stops at once, so that a failing
  executable does not join anything.
* A socket bound or connected from Python (the bridge's WebSocket server, for one).
"""
import os
import sys

PROBE = os.environ['RL_HELP_PROBE']


def record(what: str) -> None:
    with open(PROBE, 'a', encoding='utf-8') as f:
        f.write(what + '\n')


def audit(event, args):
    if event in ('socket.bind', 'socket.connect'):
        record(f'{event} {args[1]!r}')


sys.addaudithook(audit)

import rclpy.context  # noqa: E402 - after the hook, so rclpy's own imports are watched too


def refuse_init(self, *args, **kwargs):
    record('rclpy Context.init')
    os._exit(97)


rclpy.context.Context.init = refuse_init
