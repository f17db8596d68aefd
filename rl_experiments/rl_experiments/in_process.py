"""The env node and agent node's lock-step loop in one process, without ROS.

Same environment, same algorithm factory, same seeds and the same order of calls as the two
nodes (the env seeds its first reset only; the agent answers each state, learns from each
transition before choosing the next action, and ends an episode after its last transition), so
a run here is the run through the nodes, step for step, only faster: what lets the comparison
experiment cover many seeds, and what its test checks against real node processes.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rl_agent_node.algorithms import ALGORITHMS, needs_model
from rl_agent_node.finite_horizon import policy_return
from rl_env_node.envs.frozen_lake import FrozenLakeConfig, describe, make_frozen_lake, \
    tabular_model


@dataclass
class RunResult:
    returns: list = field(default_factory=list)       # per episode, training then evaluation
    lengths: list = field(default_factory=list)
    evaluation: list = field(default_factory=list)    # per episode: greedy (no learning)?
    checkpoints: list = field(default_factory=list)   # (training episodes, exact greedy value)
    q_snapshots: list = field(default_factory=list)   # the Q-table at each checkpoint
    algo: object = None


def greedy_value(model, q: np.ndarray, horizon: int) -> float:
    """The exact success probability of the first-index greedy policy of ``q``."""
    return policy_return(model, np.asarray(q).argmax(axis=1), horizon)


def description_of(env_config: FrozenLakeConfig, env, seed: int) -> dict:
    """The parts of the env node's description the algorithm factories read."""
    return dict(describe(env_config, env), seed=seed, num_envs=1, observation_size=1)


def run_in_process(env_config: FrozenLakeConfig, env_seed: int, algorithm: str, algo_config,
                   agent_seed: int, train_episodes: int, eval_episodes: int = 0,
                   checkpoint_every: int = 0) -> RunResult:
    env = make_frozen_lake(env_config)
    model = tabular_model(env)
    horizon = env_config.max_episode_steps
    _, factory = ALGORITHMS[algorithm]
    rng = np.random.default_rng(agent_seed)
    extra = {'model': model} if needs_model(algorithm) else {}
    algo = factory(algo_config, description_of(env_config, env, env_seed), rng, **extra)
    result = RunResult(algo=algo)
    try:
        for episode in range(train_episodes + eval_episodes):
            training = episode < train_episodes
            obs, _ = env.reset(seed=env_seed if episode == 0 else None)
            state, ret, length = int(obs), 0.0, 0
            while True:
                action = algo.select_action(state, explore=training)
                obs, reward, terminated, truncated, _ = env.step(action)
                if training:
                    algo.update(state, action, float(reward), int(obs), bool(terminated))
                ret += float(reward)
                length += 1
                if terminated or truncated:
                    break
                state = int(obs)
            result.returns.append(ret)
            result.lengths.append(length)
            result.evaluation.append(not training)
            if training:
                algo.end_episode()
                done = episode + 1
                if checkpoint_every and done % checkpoint_every == 0:
                    q = np.array(algo.q, dtype=np.float64)
                    result.q_snapshots.append(q)
                    result.checkpoints.append((done, greedy_value(model, q, horizon)))
    finally:
        env.close()
    return result
