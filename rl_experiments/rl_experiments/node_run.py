"""One training run through real node processes: env_node and agent_node, watched over ROS.

The counterpart of :func:`rl_experiments.in_process.run_in_process` for the same seeds: the agent
trains ``train_episodes`` episodes, switches itself to greedy evaluation (its
``train_episodes`` parameter), and everything it reports comes back over topics only: episode
statistics and the Q-table snapshots (``q_table_every``). The caller owns the rclpy context and
the DDS isolation (``ROS_DOMAIN_ID``, ``ROS_AUTOMATIC_DISCOVERY_RANGE``).
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

import numpy as np

from rl_msgs_py import contract
from rl_runtime.launching import Launch, NodeExited
from rl_runtime.monitor import RunMonitor
from rl_runtime.run_launch import RunDescription, start_run


class NodeRunError(RuntimeError):
    pass


@dataclass
class NodeRunResult:
    returns: list = field(default_factory=list)
    lengths: list = field(default_factory=list)
    evaluation: list = field(default_factory=list)
    q_tables: list = field(default_factory=list)     # snapshots received, in order
    snapshots_expected: int = 0                      # snapshots the agent published
    seconds: float = 0.0


def env_parameters(env_config, seed: int) -> dict:
    """The env node's parameters for a FrozenLake config (defaults left out)."""
    params = {'seed': seed, 'map_name': env_config.map_name,
              'is_slippery': env_config.is_slippery,
              'max_episode_steps': env_config.max_episode_steps}
    if env_config.desc:
        params['desc'] = list(env_config.desc)
    return params


def agent_parameters(algorithm: str, algo_config, seed: int, train_episodes: int,
                     q_table_every: int = 0) -> dict:
    return {'algorithm': algorithm, 'seed': seed, 'train_episodes': train_episodes,
            'q_table_every': q_table_every, **algo_config.as_dict()}


def run_through_nodes(env_params: dict, agent_params: dict, train_episodes: int,
                      eval_episodes: int = 0, namespace: str = '/node_run',
                      log_dir: str = os.path.join('log', 'node_run'),
                      env: dict | None = None, timeout: float = 900.0) -> NodeRunResult:
    result = NodeRunResult()
    start = time.monotonic()
    every = int(agent_params.get('q_table_every', 0))
    # One snapshot per q_table_every training episodes, and one at the switch to eval.
    result.snapshots_expected = (train_episodes // every if every else 0) + 1
    monitor = RunMonitor(namespace=namespace,
                         name=f'node_run_monitor_{os.getpid()}_{int(start * 1e3) % 10**6}')
    try:
        with Launch(log_dir, env) as launch:
            # No snapshot may go out before this monitor listens (a latched topic would
            # replay only the last one), nor a step before everything is matched.
            start_run(launch, monitor, RunDescription(
                namespace, env_params, agent_params,
                ready=lambda m: m.count_publishers(
                    contract.qualified(namespace, contract.TOPIC_Q_TABLE)) > 0))

            def done():
                episodes = monitor.episodes
                return bool(launch.failed()) or (
                    sum(not e['evaluation'] for e in episodes) >= train_episodes
                    and sum(e['evaluation'] for e in episodes) >= eval_episodes)
            finished = monitor.spin_until(done, timeout)
            # The last snapshots ride another topic than the statistics.
            monitor.spin_until(lambda: len(monitor.q_tables) >= result.snapshots_expected, 3.0)
            try:
                launch.check_alive(1500)
            except NodeExited as exc:
                raise NodeRunError(str(exc)) from None
            if not finished:
                raise NodeRunError(f'timed out after {timeout} s with '
                                   f'{len(monitor.episodes)} episodes')
    finally:
        monitor.destroy_node()
    result.q_tables = list(monitor.q_tables)
    episodes = sorted(monitor.episodes, key=lambda e: e['episode_id'])
    episodes = [e for e in episodes if e['env_index'] == 0][:train_episodes + eval_episodes]
    result.returns = [e['return'] for e in episodes]
    result.lengths = [e['length'] for e in episodes]
    result.evaluation = [e['evaluation'] for e in episodes]
    result.seconds = time.monotonic() - start
    return result


def matches_snapshots(received: list, published: list) -> bool:
    """Whether the snapshots ``received`` over ROS are the tail of those the agent
    ``published`` (a late match can lose the first ones, never the last)."""
    return 0 < len(received) <= len(published) and all(
        np.array_equal(a, b) for a, b in zip(received, published[len(published) -
                                                                  len(received):]))
