"""Starting the recorder from a launcher (the demo, tests): its command line and a handshake.

    recording = Recording('bags', namespace='/demo')
    group.start('recorder', recording.command())      # before any node of the run
    until recording.matched(): the recorder is subscribed (check that it is still alive)
    start the env node with start:=on_reset, and the agent node
    until recording.matched(('state', 'reward', 'action', 'description'),
                            nodes=('env_node', 'agent_node')) and the two nodes are matched
    call the env's reset service; run; stop the nodes
    stop the recorder last (SIGINT): it takes what is still queued, then closes the bag.

A recorder whose bag was cut short (a full disk) closes it, says so in one line and exits with
``EXIT_BAG_CUT_SHORT``: :attr:`Recording.may_end`, for a launcher that carries on without it
(``RunDescription(..., recording=recording, on_recorder_end=...)``).

Why: the recorder's subscriptions are volatile, so a message published before the recorder has
matched its writer is not in the bag. Only the reset starts the episodes, and it is called when
every writer of the run is matched (``rl_runtime.run_launch.start_run`` does all of this).
"""
from __future__ import annotations

import json
import os
import time

from ament_index_python.packages import get_package_prefix

from rl_bag.writer import EXIT_BAG_CUT_SHORT
from rl_msgs_py import contract


def bag_command(verb: str) -> list[str]:
    """``[<prefix>/lib/rl_bag/bag, VERB]``: ``ros2 bag VERB`` (``scripts/ros2 bag VERB``)."""
    return [os.path.join(get_package_prefix('rl_bag'), 'lib', 'rl_bag', 'bag'), verb]


def default_bag_name(prefix: str = 'run', bags_dir: str = '.') -> str:
    """``PREFIX_YYYY_MM_DD-HH_MM_SS``, as ``ros2 bag record`` names a bag, with ``_2``,
    ``_3``... when ``bags_dir`` already holds it (two runs started in one second)."""
    stamped = time.strftime(f'{prefix}_%Y_%m_%d-%H_%M_%S')
    name, copy = stamped, 1
    while os.path.lexists(os.path.join(bags_dir, name)):
        copy += 1
        name = f'{stamped}_{copy}'
    return name


class Recording:
    """One bag to be recorded: where it goes and how to start and await its recorder."""

    may_end = (EXIT_BAG_CUT_SHORT,)     # the recorder's exit when its bag was cut short

    def __init__(self, bags_dir: str = 'bags', name: str | None = None,
                 namespace: str | None = None, ready_dir: str | None = None,
                 parameters: dict | None = None):
        self.bag_dir = os.path.join(bags_dir, name or default_bag_name('run', bags_dir))
        self.namespace = namespace
        self.ready_file = os.path.join(ready_dir or bags_dir,
                                       f'.{os.path.basename(self.bag_dir)}.ready')
        self.parameters = dict(parameters or {})

    def command(self) -> list[str]:
        if os.path.exists(self.ready_file):
            os.remove(self.ready_file)
        cmd = [*bag_command('record'), '--ros-args']
        if self.namespace:
            cmd += ['-r', f'__ns:={self.namespace}']
        params = {'output': self.bag_dir, 'ready_file': self.ready_file, **self.parameters}
        for name, value in params.items():
            cmd += ['-p', f'{name}:={_format(value)}']
        return cmd

    def state(self) -> dict | None:
        try:
            with open(self.ready_file, encoding='utf-8') as f:
                return json.load(f)
        except (OSError, ValueError):
            return None

    def matched(self, topics=(), nodes=()) -> bool:
        """Whether the recorder is ready, each topic has a publisher matched with its
        subscription, and each node's parameters are recorded (or the recorder gave up on
        them: it logs that); relative names resolve in the namespace. Never blocks."""
        state = self.state()
        if state is None:
            return False
        harvested = set(state.get('parameters', ()))
        return all(state.get('matched', {}).get(self._absolute(t), 0) > 0 for t in topics) \
            and all(self._absolute(n) in harvested for n in nodes)

    @staticmethod
    def why_ended(log: str) -> str:
        """What the recorder said when it ended (its last ``recorder:`` line), from its log."""
        said = [line for line in log.splitlines() if line.startswith('recorder: ')]
        return said[-1][len('recorder: '):] if said else 'the recorder ended'

    def _absolute(self, name: str) -> str:
        return name if name.startswith('/') else contract.qualified(self.namespace or '', name)


def _format(value) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple, str)):
        return json.dumps(list(value) if not isinstance(value, str) else value)
    return str(value)
