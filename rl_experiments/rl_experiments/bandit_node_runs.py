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

from rl_msgs_py import contract
from rl_runtime.launching import Launch
from rl_runtime.monitor import ActionCounts, RegretRows, RunMonitor
from rl_runtime.run_launch import RunDescription, start_run


@dataclass
class SeedsRun:
    """One episode of every run, as the nodes reported it on ROS."""
    final_regret: np.ndarray     # (R,) cumulative regret after T pulls, from the env's rows
    optimal_share: np.ndarray    # (R,) share of optimal pulls
    counts: np.ndarray           # (R, K) pulls per arm, from the agent's action_counts
    seconds: float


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
    horizon = env_config.horizon
    regret, counts = RegretRows(runs), ActionCounts()
    monitor = RunMonitor(namespace=namespace, name='bandit_seeds_monitor',
                         handlers=(regret, counts))

    def done() -> bool:
        return bool((regret.pulls >= horizon).all() and counts.counts is not None
                    and (counts.counts.sum(axis=1) >= horizon).all())
    start = time.monotonic()
    try:
        with Launch(log_dir) as launch:
            start_run(launch, monitor, RunDescription(
                namespace, env_parameters, agent_parameters,
                ready=lambda m: m.matched_writers(contract.TOPIC_REGRET) > 0))

            def finished():
                launch.check_alive()
                return done()
            if not monitor.spin_until(finished, timeout):
                raise TimeoutError(f'{int((regret.pulls >= horizon).sum())} of {runs} runs '
                                   f'finished within {timeout:.0f} s (logs in {log_dir}/)')
    finally:
        monitor.destroy_node()
    return SeedsRun(regret.cumulative.copy(), regret.optimal / horizon,
                    counts.counts.copy(), time.monotonic() - start)
