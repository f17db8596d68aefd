"""Many bandit seeds through the nodes at once: one env node serving every seed as a row.

Seeds s0 .. s0 + R - 1 are the R envs of one env node (env i is seeded s0 + i) and the R runs
of one agent node (run r draws from default_rng(a0 + r), a0 = s0 + 1,000,000): exactly the runs
``bandit_runs.run_bandits`` makes for those seeds, so the per-seed results must be
identical. One message each way per pull of all R runs, so a hundred seeds of 10,000 pulls take
minutes, not hours.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass

import numpy as np
from std_msgs.msg import Float64MultiArray, Int64MultiArray

from rl_msgs_py import codec, contract
from rl_runtime.hot_path import create_hot_subscription
from rl_runtime.launching import Launch
from rl_runtime.monitor import RunMonitor
from rl_runtime.run_launch import start_run, wait_matched


@dataclass
class SeedsRun:
    """One episode of every run, as the nodes reported it on ROS."""
    final_regret: np.ndarray     # (R,) cumulative regret after T pulls, from the env's rows
    optimal_share: np.ndarray    # (R,) share of optimal pulls
    counts: np.ndarray           # (R, K) pulls per arm, from the agent's action_counts
    seconds: float


class SeedsMonitor(RunMonitor):
    """Follows episode 0 of every row: the env's regret rows, the agent's action counts."""

    def __init__(self, namespace: str, runs: int, horizon: int):
        super().__init__(namespace=namespace, name='bandit_seeds_monitor')
        self.horizon = horizon
        self.final = np.full(runs, np.nan)
        self.optimal = np.zeros(runs, dtype=np.int64)
        self.counts = None
        self.regret_sub = create_hot_subscription(self, Float64MultiArray, contract.TOPIC_REGRET,
                                                  self._on_regret, contract.STATS_QOS)
        self.create_subscription(Int64MultiArray, contract.TOPIC_ACTION_COUNTS,
                                 self._on_counts, contract.LATCHED_QOS)

    def _on_regret(self, data: bytes) -> None:
        b = codec.decode_regret(data)
        first = b.episode_id == 0
        np.add.at(self.optimal, b.env_index[first], b.optimal[first].astype(np.int64))
        last = first & (b.step_id == self.horizon)
        self.final[b.env_index[last]] = b.cumulative_regret[last]

    def _on_counts(self, msg) -> None:
        self.counts = codec.decode_action_counts(msg)

    def done(self) -> bool:
        return bool(np.isfinite(self.final).all() and self.counts is not None
                    and (self.counts.sum(axis=1) >= self.horizon).all())


def run_seeds_through_nodes(env_config, algorithm: str, parameters: dict, first_seed: int,
                            runs: int, agent_seed_offset: int, namespace: str, log_dir: str,
                            timeout: float) -> SeedsRun:
    """Seeds ``first_seed .. first_seed + runs - 1``, one episode each, through the nodes."""
    env_parameters = dict(env_id='Bandit-v0', seed=int(first_seed), num_envs=int(runs), **{
        k: v for k, v in env_config.as_dict().items() if not (k == 'probs' and not v)})
    # Every run's first episode trains; the agent then only exploits (and keeps its counts).
    agent_parameters = dict(algorithm=algorithm, seed=int(first_seed + agent_seed_offset),
                            train_episodes=int(runs), q_table_every=0, snapshot_period=0.5,
                            **parameters)
    os.makedirs(log_dir, exist_ok=True)
    monitor = SeedsMonitor(namespace, runs, env_config.horizon)
    start = time.monotonic()
    try:
        with Launch(log_dir) as launch:
            start_run(launch, monitor, namespace, env_parameters=env_parameters,
                      agent_parameters=agent_parameters, start=False)
            if not monitor.spin_until(lambda: monitor.regret_sub.get_publisher_count() > 0
                                      or bool(launch.failed()), 60.0):
                raise TimeoutError('the env node never published regret')
            wait_matched(launch, monitor)
            monitor.reset_env()

            def finished():
                launch.check_alive()
                return monitor.done()
            if not monitor.spin_until(finished, timeout):
                raise TimeoutError(f'{int(np.isfinite(monitor.final).sum())} of {runs} runs '
                                   f'finished within {timeout:.0f} s (logs in {log_dir}/)')
    finally:
        monitor.destroy_node()
    return SeedsRun(monitor.final.copy(), monitor.optimal / env_config.horizon,
                    monitor.counts.copy(), time.monotonic() - start)
