"""Bandit runs, in-process: the env's arms and the agent's strategy, without ROS.

The same classes as the nodes, driven the way the nodes drive them: run r is a ``Bandit-v0``
env reset with ``env_seeds[r]`` and the strategy an agent node seeded with ``agent_seeds[r]``
would build; per pull the strategy selects, the arms pay, the strategy learns. Thousands of
runs go side by side as arrays, each on its own random streams, so every run is the run a pair
of node processes with the same seeds produces (``tests/test_bandit_nodes.py`` checks it).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from rl_agent_node.bandits import STRATEGIES, build_strategy
from rl_env_node.envs.bandit import BanditConfig, describe, seeded_arms

# The 10-arm Bernoulli instance of docs/bandits.md: the best arm (3, 0.8) is the fourth, the
# closest rival (7, 0.7) 0.1 behind; gaps from 0.1 to 0.7.
STATED_INSTANCE = (0.30, 0.55, 0.20, 0.80, 0.45, 0.60, 0.10, 0.70, 0.35, 0.50)

# The agent's seed is the env's plus this: the env and the agent build their generators the same
# way, so equal seeds would give both the very same stream.
AGENT_SEED_OFFSET = 1_000_000

# Strategies as run by the experiments and the demo: label -> (algorithm, its parameters).
PRESETS = {
    'greedy': ('greedy', {}),
    'epsilon_greedy': ('epsilon_greedy', {'epsilon': 0.1}),
    'epsilon_decay': ('epsilon_greedy', {'epsilon': 1.0, 'epsilon_schedule': 'decay',
                                         'epsilon_decay_c': 5.0}),
    'optimistic': ('optimistic_greedy', {'initial_value': 1.0, 'prior_weight': 5.0}),
    'ucb_hoeffding': ('ucb_hoeffding', {'p': 0.01}),
    'ucb1': ('ucb1', {}),
    'thompson': ('thompson', {}),
    'constant_step': ('constant_step', {'epsilon': 0.1, 'step_size': 0.1}),
}


def agent_seeds_for(env_seeds) -> np.ndarray:
    return np.asarray(env_seeds, dtype=np.int64) + AGENT_SEED_OFFSET


@dataclass
class BanditRuns:
    """Runs of one strategy, summarised per pull t = 1..T (index t - 1)."""
    label: str
    env_seeds: np.ndarray
    theta0: np.ndarray            # (R, K) the instances
    regret_sum: np.ndarray        # (T,) sum over runs of the cumulative regret after t pulls
    regret_sumsq: np.ndarray      # (T,) sum of its squares
    optimal_pulls: np.ndarray     # (T,) runs whose pull t was of an optimal arm
    final_regret: np.ndarray      # (R,)
    counts: np.ndarray            # (R, K) pulls per arm
    q: np.ndarray                 # (R, K) the strategy's final estimates
    theta: np.ndarray             # (R, K) the arms' values after the last pull (drift)
    actions: np.ndarray | None = None   # (R, T) when recorded
    regret: np.ndarray | None = None    # (R, T) cumulative regret, when recorded
    optimal_counts: np.ndarray | None = None   # (R,) pulls of an optimal arm per run

    @property
    def runs(self) -> int:
        return len(self.env_seeds)

    def mean_regret(self) -> np.ndarray:
        return self.regret_sum / self.runs

    def standard_error(self) -> np.ndarray:
        n = self.runs
        var = np.maximum(self.regret_sumsq / n - self.mean_regret() ** 2, 0.0) * n / max(n - 1, 1)
        return np.sqrt(var / n)


def reward_range(env_config: BanditConfig):
    """The env's rewards as its node describes them to the agent ([low, high], None:
    unbounded): what a strategy is fitted to (``build_strategy``)."""
    return tuple(describe(env_config, None)['reward_range'])


def strategy_config(env_config: BanditConfig, algorithm: str, parameters: dict):
    """The validated config ``algorithm`` runs with on this env, as the agent node builds it:
    ``ConfigError`` names a bad parameter, ``RewardRangeError`` says why the strategy cannot
    serve the env."""
    config_cls, cls = STRATEGIES[algorithm]
    return cls.for_rewards(config_cls(**parameters), reward_range(env_config))


# How often (in pulls) run_bandits reports its progress.
PROGRESS_EVERY = 64


def run_bandits(env_config: BanditConfig, algorithm: str, parameters: dict, env_seeds,
                agent_seeds=None, label: str | None = None, record: bool = False,
                block: int = 1024, *,
                progress: Callable[[int], None] | None = None) -> BanditRuns:
    """One episode (``env_config.horizon`` pulls) per seed, all seeds at once; ``progress``
    (optional) is called with the number of pulls done since its last call."""
    env_seeds = np.asarray(env_seeds, dtype=np.int64)
    agent_seeds = agent_seeds_for(env_seeds) if agent_seeds is None else np.asarray(agent_seeds)
    arms = seeded_arms(env_config, env_seeds, block=block)
    strategy = build_strategy(algorithm, STRATEGIES[algorithm][0](**parameters),
                              env_config.arms,
                              [np.random.default_rng(int(s)) for s in agent_seeds],
                              reward_range(env_config), block=block)
    horizon, runs = env_config.horizon, len(env_seeds)
    regret_sum, regret_sumsq = np.zeros(horizon), np.zeros(horizon)
    optimal_pulls = np.zeros(horizon, dtype=np.int64)
    optimal_counts = np.zeros(runs, dtype=np.int64)
    actions = np.zeros((runs, horizon), dtype=np.int32) if record else None
    regret = np.zeros((runs, horizon)) if record else None
    reported = 0
    for t in range(horizon):
        a = strategy.select(explore=True)
        rewards, _, optimal = arms.pull(a)
        strategy.learn(a, rewards)
        cumulative = arms.cumulative_regret
        regret_sum[t] = cumulative.sum()
        regret_sumsq[t] = np.dot(cumulative, cumulative)
        optimal_pulls[t] = optimal.sum()
        optimal_counts += optimal
        if record:
            actions[:, t] = a
            regret[:, t] = cumulative
        if progress is not None and ((t + 1) % PROGRESS_EVERY == 0 or t + 1 == horizon):
            progress(t + 1 - reported)
            reported = t + 1
    return BanditRuns(label or algorithm, env_seeds, arms.theta0, regret_sum, regret_sumsq,
                     optimal_pulls, arms.cumulative_regret.copy(), strategy.counts.copy(),
                     strategy.q.copy(), arms.theta.copy(), actions, regret, optimal_counts)


def run_preset(env_config: BanditConfig, label: str, env_seeds, **kwargs) -> BanditRuns:
    algorithm, parameters = PRESETS[label]
    return run_bandits(env_config, algorithm, parameters, env_seeds, label=label, **kwargs)
