"""A2C: the A3C worker and learner (``a3c``) stepped in turn in one process.

W workers, each with its own env, take one env step each in round-robin order; a worker that
completes segments hands its gradient to the learner, which applies it at once, and a worker
takes the learner's newest parameters before each step. So no gradient is stale (staleness 0),
and a run is a pure function of its seed: the learner starts from ``seed``, worker w and its
env from ``seed + w`` (the worker's generator is tagged, so it does not repeat the env's draws).
All the per-step work is the worker's and the learner's; this loop only moves data between
them, as the nodes will.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from rl_agent_node.a3c import ActorCriticLearner, ActorCriticWorker
from rl_agent_node.actor_critic import ActorCriticConfig
from rl_core.batches import Transitions


@dataclass
class A2CRun:
    learner: ActorCriticLearner
    workers: list[ActorCriticWorker]
    env_steps: int = 0
    episodes: int = 0
    evaluations: list[tuple[int, float]] = field(default_factory=list)  # (env steps, score)
    steps_to_target: int | None = None     # env steps at the first score >= stop_at


def train_a2c(env_factory: Callable, workers: int, config: ActorCriticConfig, seed: int,
              max_env_steps: int, eval_every: int = 0,
              evaluate: Callable[[np.ndarray], float] | None = None,
              stop_at: float | None = None) -> A2CRun:
    """Trains for ``max_env_steps`` env steps in all. Every ``eval_every`` steps (0: never)
    ``evaluate(greedy policy)`` scores the learner's greedy policy; training stops early at the
    first score >= ``stop_at`` when given."""
    if workers < 1:
        raise ValueError(f'workers must be at least 1, got {workers}')
    envs = [env_factory() for _ in range(workers)]
    n_states, n_actions = int(envs[0].observation_space.n), int(envs[0].action_space.n)
    learner = ActorCriticLearner(config, n_states, n_actions, seed)
    run = A2CRun(learner, [ActorCriticWorker(config, n_states, n_actions, seed + w, rows=(0,))
                           for w in range(workers)])
    states = [int(env.reset(seed=seed + w)[0]) for w, env in enumerate(envs)]
    row = np.zeros(1, dtype=np.int64)
    while run.env_steps < max_env_steps:
        w = run.env_steps % workers
        worker, env = run.workers[w], envs[w]
        if worker.version < learner.version:       # the learner's latest, before acting
            worker.set_parameters(*learner.parameters())
        state = np.array([states[w]])
        action = worker.act(row, state)
        next_state, reward, terminated, truncated, _ = env.step(int(action[0]))
        worker.learn(Transitions(row, state, action, np.array([float(reward)]),
                                 np.array([int(next_state)]), np.array([terminated]),
                                 np.array([truncated])))
        for gradient in worker.take_gradients():
            learner.apply(gradient)
        if terminated or truncated:
            worker.end_episodes([0])
            run.episodes += 1
            next_state = env.reset()[0]
        states[w] = int(next_state)
        run.env_steps += 1
        if eval_every and evaluate is not None and run.env_steps % eval_every == 0:
            score = float(evaluate(learner.greedy_policy()))
            run.evaluations.append((run.env_steps, score))
            if stop_at is not None and score >= stop_at:
                run.steps_to_target = run.env_steps
                break
    for env in envs:
        env.close()
    return run
