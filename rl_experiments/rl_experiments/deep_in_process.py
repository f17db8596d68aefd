"""The deep learners (``dqn``, ``ppo``, ``a2c``, ``td3``, and A3C's roles as ``a3c``) trained
in one process over a Gymnasium vector env, CleanRL style: one loop, read top to bottom.

Env row i is reset once with ``seed + i`` and then auto-resets in the same step (Gymnasium's
SAME_STEP mode), so each transition's next state is the final observation of an episode that
ended, and the next action is chosen from the new episode's first observation. The learner's
generator is derived from ``seed`` with the agent's tag (``algorithm.agent_generator``), so it
never repeats the env's draws, and a seed reproduces a run exactly.

A run stops after ``max_steps`` transitions (env steps summed over the rows), or as soon as
the mean return of the last ``window`` finished training episodes reaches ``target`` (Gym's
"solved": the env spec's reward threshold).
"""
from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np

from rl_agent_node.a3c import ActorCriticLearner, ActorCriticWorker
from rl_agent_node.actor_critic import ActorCriticConfig
from rl_agent_node.algorithms import build_algorithm
from rl_agent_node.blas import limit_blas_threads
from rl_agent_node.dqn import DQN, DQNConfig
from rl_agent_node.ppo import A2C, PPO, A2CConfig, PPOConfig
from rl_agent_node.td3 import TD3, TD3Config
from rl_core.batches import Transitions
from rl_msgs_py import spaces


class A3CTeam:
    """A3C's learner and its workers (``rl_agent_node.a3c``, the roles the A3C nodes run),
    behind the learner interface of the loop below.

    Worker w serves the ``envs_per_worker`` rows from ``w * envs_per_worker`` on, as a
    worker node serves the envs of its own env node: it acts for them together and sends one
    gradient over the segments of its rows that a step completed. Worker w's generator comes
    from ``seed + w``, the learner's from ``seed``. Each batch step every worker takes the
    learner's newest parameters before it acts, and after the step the gradients the step
    completed go to the learner in worker order, so worker w's is w versions stale: W
    asynchronous workers running at one speed, made deterministic.
    """

    def __init__(self, config: ActorCriticConfig, obs_size: int, n_actions: int, seed: int,
                 n_envs: int, envs_per_worker: int = 1):
        if config.inputs != 'vector':
            raise ValueError('a3c on a Box observation needs inputs=vector')
        if envs_per_worker < 1 or n_envs % envs_per_worker:
            raise ValueError(f'envs_per_worker must be a positive divisor of the {n_envs} '
                             f'envs, got {envs_per_worker}')
        self.envs_per_worker = envs_per_worker
        self.learner = ActorCriticLearner(config, obs_size, n_actions, seed)
        self.workers = [
            ActorCriticWorker(config, obs_size, n_actions, seed + w,
                              rows=tuple(range(w * envs_per_worker, (w + 1) * envs_per_worker)))
            for w in range(n_envs // envs_per_worker)]

    @property
    def params(self) -> dict[str, np.ndarray]:
        return self.learner.params

    def _by_worker(self, rows) -> dict[int, np.ndarray]:
        """Worker -> the positions in ``rows`` of its rows, in order."""
        owners = np.asarray(rows, dtype=np.int64) // self.envs_per_worker
        return {int(w): np.flatnonzero(owners == w) for w in np.unique(owners)}

    def act(self, rows, states, explore: bool = True) -> np.ndarray:
        rows = np.asarray(rows, dtype=np.int64)
        actions = np.empty(len(rows), np.int64)
        for w, at in self._by_worker(rows).items():
            worker = self.workers[w]
            if worker.version < self.learner.version:
                worker.set_parameters(*self.learner.parameters())
            actions[at] = worker.act(rows[at], states[at], explore)
        return actions

    def learn(self, batch: Transitions) -> None:
        columns = [np.asarray(getattr(batch, name)) for name in batch.__dataclass_fields__]
        for w, at in self._by_worker(batch.rows).items():
            self.workers[w].learn(Transitions(*(column[at] for column in columns)))
        for worker in self.workers:
            for gradient in worker.take_gradients():
                self.learner.apply(gradient)

    def end_episodes(self, rows) -> None:
        """Nothing to do: a worker's segment ends with its episode."""


LEARNERS = {'dqn': (DQNConfig, DQN), 'ppo': (PPOConfig, PPO), 'a2c': (A2CConfig, A2C),
            'td3': (TD3Config, TD3), 'a3c': (ActorCriticConfig, A3CTeam)}


def make_learner(name: str, config, observation_space, action_space, seed: int,
                 env_id: str = '', n_envs: int = 1, envs_per_worker: int = 1):
    """The learner ``name`` for these Gymnasium spaces, as the agent node builds it from an
    env's description (a Box observation; a Discrete action for ``dqn`` and ``a3c``, a Box
    one for ``td3``, either for ``ppo`` / ``a2c``; DescriptionError, a ValueError, naming the
    space it cannot handle); ``a3c`` (the A3C nodes' roles) has a worker for each of the
    ``envs_per_worker`` of the ``n_envs`` rows."""
    if name == 'a3c':
        if not isinstance(observation_space, gym.spaces.Box) \
                or not isinstance(action_space, gym.spaces.Discrete):
            raise ValueError(f'a3c needs a Box observation and Discrete actions, the env has '
                             f'{observation_space} and {action_space}')
        return A3CTeam(config, int(np.prod(observation_space.shape)), int(action_space.n),
                       seed, n_envs, envs_per_worker)
    description = {'env_id': env_id, 'observation_space': spaces.to_json(observation_space),
                   'action_space': spaces.to_json(action_space)}
    return build_algorithm(name, config, description, seed, 1)


@dataclass
class TrainingRun:
    env_id: str
    algorithm: str
    seed: int
    n_envs: int
    returns: list = field(default_factory=list)       # finished training episodes, in order
    episode_ends: list = field(default_factory=list)  # transitions when each one finished
    env_steps: int = 0
    seconds: float = 0.0
    solved: bool = False        # the last ``window`` episodes' mean reached the target
    learner: object = None

    def last_mean(self, window: int = 100) -> float | None:
        return float(np.mean(self.returns[-window:])) if len(self.returns) >= window else None


def train(env_id: str, algorithm: str, config, seed: int, n_envs: int = 1,
          max_steps: int = 100_000, target: float | None = None, window: int = 100,
          progress=None, progress_every: int = 10_000,
          envs_per_worker: int = 1) -> TrainingRun:
    """``progress(run)``, if given, is called every ``progress_every`` transitions;
    ``envs_per_worker``: the rows each A3C worker serves (``a3c`` only)."""
    limit_blas_threads(1)
    envs = gym.make_vec(env_id, num_envs=n_envs, vectorization_mode='sync',
                        vector_kwargs={'autoreset_mode': gym.vector.AutoresetMode.SAME_STEP})
    learner = make_learner(algorithm, config, envs.single_observation_space,
                           envs.single_action_space, seed, env_id, n_envs,
                           envs_per_worker)
    run = TrainingRun(env_id, algorithm, seed, n_envs, learner=learner)
    rows = np.arange(n_envs)
    episode_return = np.zeros(n_envs)
    recent = deque(maxlen=window)
    start = time.perf_counter()
    action_dtype = envs.single_action_space.dtype
    obs, _ = envs.reset(seed=seed)
    try:
        while run.env_steps < max_steps:
            actions = learner.act(rows, obs, True)
            # In the space's dtype (a Box's float32), as the env node hands them to its env:
            # the seeded run is then the nodes' run.
            next_obs, rewards, terminated, truncated, info = envs.step(
                actions.astype(action_dtype, copy=False))
            done = terminated | truncated
            # An ended row's next_obs is already the next episode's first observation.
            final_obs = next_obs.copy()
            if done.any():
                final_obs[done] = np.stack(info['final_obs'][done])
            learner.learn(Transitions(rows, obs, actions, rewards, final_obs, terminated,
                                      truncated))
            run.env_steps += n_envs
            episode_return += rewards
            if done.any():
                for row in np.flatnonzero(done).tolist():
                    run.returns.append(float(episode_return[row]))
                    run.episode_ends.append(run.env_steps)
                    recent.append(episode_return[row])
                    episode_return[row] = 0.0
                learner.end_episodes(rows[done])
                if target is not None and len(recent) == window \
                        and np.mean(recent) >= target:
                    run.solved = True
                    break
            obs = next_obs
            if progress is not None and run.env_steps % progress_every < n_envs:
                run.seconds = time.perf_counter() - start
                progress(run)
    finally:
        envs.close()
    run.seconds = time.perf_counter() - start
    return run


def evaluate(learner, env_id: str, episodes: int, seed: int,
             explore: bool = False) -> list[float]:
    """Returns of ``episodes`` greedy episodes (mean action, argmax; ``explore``: the
    learner's exploring actions instead), one env, seeds ``seed``, ``seed + 1``, ..."""
    env = gym.make(env_id)
    returns = []
    try:
        for episode in range(episodes):
            obs, _ = env.reset(seed=seed + episode)
            total, done = 0.0, False
            while not done:
                action = learner.act(np.zeros(1, np.int64), obs[None, :], explore)[0]
                obs, reward, terminated, truncated, _ = env.step(action)
                total += float(reward)
                done = terminated or truncated
            returns.append(total)
    finally:
        env.close()
    return returns
