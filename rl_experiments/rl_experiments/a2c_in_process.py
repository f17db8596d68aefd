"""A2C, the synchronous twin of A3C, in one process: W (env server, agent stream server with
an ``a3c_worker``) pairs, the very classes of the env and agent nodes, stepped in turn by
``rl_core.rollout.Lockstep``, with the learner in between.

Before each of its steps a worker takes the learner's newest parameters; the gradients its
step completes go to the learner at once (``delay``: only after that many later gradients, an
artificial staleness for the study). So with ``delay=0`` no gradient is stale and a run is a
pure function of its seed: the learner starts from ``seed``, worker w and its env from
``seed + w`` (the worker's generator is tagged, so it never repeats the env's draws). Every
``eval_every`` env steps the learner's greedy policy (argmax pi) is scored exactly.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

from rl_agent_node.a3c import A3CWorkerConfig, ActorCriticLearner
from rl_agent_node.finite_horizon import policy_return
from rl_core.rollout import Lockstep
from rl_env_node.envs.frozen_lake import FrozenLakeConfig, make_frozen_lake, tabular_model
from rl_experiments.in_process import make_servers


@dataclass
class A2CRun:
    learner: ActorCriticLearner
    workers: list
    env_steps: int = 0
    episodes: int = 0
    evaluations: list = field(default_factory=list)   # (env steps, exact greedy value)
    steps_to_target: int | None = None    # env steps at the first evaluation >= stop_at


class LakeScore:
    """The exact probability that a policy reaches the goal within the lake's step limit."""

    def __init__(self, env_config: FrozenLakeConfig):
        self.model = tabular_model(make_frozen_lake(env_config))
        self.horizon = env_config.max_episode_steps

    def __call__(self, policy) -> float:
        return policy_return(self.model, policy, self.horizon)


def train_a2c(env_config: FrozenLakeConfig, workers: int, config: A3CWorkerConfig, seed: int,
              max_env_steps: int, eval_every: int = 0, stop_at: float | None = None,
              envs_per_worker: int = 1, delay: int = 0) -> A2CRun:
    """Trains for ``max_env_steps`` env steps in all, or until the first evaluation
    >= ``stop_at``."""
    if workers < 1:
        raise ValueError(f'workers must be at least 1, got {workers}')
    if delay < 0:
        raise ValueError(f'delay must be non-negative, got {delay}')
    pairs = [Lockstep(*make_servers(env_config, seed + w, 'a3c_worker', config, seed + w,
                                    envs_per_worker)) for w in range(workers)]
    first = pairs[0].agent.core.algorithm
    learner = ActorCriticLearner(config, first.n_states, first.n_actions, seed)
    run = A2CRun(learner, [pair.agent.core.algorithm for pair in pairs])
    score = LakeScore(env_config) if eval_every else None
    in_flight: deque = deque()
    next_eval = eval_every
    try:
        turn = 0
        while run.env_steps < max_env_steps:
            pair, worker = pairs[turn % workers], run.workers[turn % workers]
            turn += 1
            if worker.version < learner.version:       # the learner's newest, before acting
                worker.set_parameters(*learner.parameters())
            before = pair.env.counters['steps']
            pair.step()
            run.env_steps += pair.env.counters['steps'] - before
            in_flight.extend(worker.take_gradients())
            while len(in_flight) > delay:
                learner.apply(in_flight.popleft())
            if score is not None and run.env_steps >= next_eval:
                next_eval += eval_every
                value = score(learner.greedy_policy())
                run.evaluations.append((run.env_steps, value))
                if stop_at is not None and value >= stop_at:
                    run.steps_to_target = run.env_steps
                    break
    finally:
        for pair in pairs:
            pair.env.env.close()
    run.episodes = sum(pair.agent.counters['episodes'] for pair in pairs)
    return run
