"""The K-armed bandit as a Gymnasium environment (the survey's section 1.2).

A Bernoulli K-armed bandit <A, R, theta>: pulling arm a pays 1 with probability theta_a, else 0.
It is an MDP with a single state (the survey's empty state set): the observation is always 0,
one step is one pull, and an episode is ``horizon`` pulls, ended by truncation (no pull is
terminal). Gaussian arms pay theta_a + sigma * N(0, 1). With ``drift`` > 0 the bandit is
non-stationary: after every pull each theta_a takes a random-walk step N(0, drift^2) (clipped to
[0, 1] for Bernoulli arms).

The env knows theta, so each step's ``info`` carries the truthful expected regret theta* -
theta_a of the pull, its running sum over the episode, and whether the pulled arm was optimal.
An agent is never shown theta: it is not in the observation, nor in the description.

Randomness: theta (when ``probs`` is empty) and the rewards come from ``self.np_random``, one
draw per pull; the drift from a generator spawned from it, K draws per pull. Both streams
advance by a fixed amount per pull whatever the actions, which lets :class:`BanditArms` run
thousands of seeds side by side with exactly the numbers each would draw alone.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding

from rl_core.config import ConfigError, ValidatedConfig, param
from rl_core.random_streams import UniformTape

ENV_ID = 'Bandit-v0'
DISTRIBUTIONS = ('bernoulli', 'gaussian')
# Keys of every step's info: the fields of the env node's `regret` topic after the header.
INFO_KEYS = ('expected_regret', 'cumulative_regret', 'optimal')


@dataclass(frozen=True)
class BanditConfig(ValidatedConfig):
    arms: int = param(10, 'Number of arms K; when probs is given it must equal its length.',
                      low=1, high=100_000)
    probs: tuple[float, ...] = param(
        (), 'The arms\' values theta: success probabilities in [0, 1] (bernoulli) or reward '
            'means (gaussian). Empty draws them from the seed: uniform on [0, 1] (bernoulli) '
            'or standard normal (gaussian).')
    distribution: str = param('bernoulli', 'Reward distribution of every arm.',
                              choices=DISTRIBUTIONS)
    reward_std: float = param(1.0, 'Standard deviation sigma of gaussian rewards.',
                              low=0.0, high=1e6, low_open=True)
    horizon: int = param(1000, 'Pulls T per episode; the episode is truncated after T pulls.',
                         low=1, high=10**9)
    drift: float = param(0.0, 'Standard deviation of the random-walk step every theta_a takes '
                              'after each pull (0: stationary arms).', low=0.0, high=1e6)

    def validate(self) -> None:
        if self.probs and len(self.probs) != self.arms:
            raise ConfigError('probs', f'{len(self.probs)} values for {self.arms} arms '
                                       f'(set arms to {len(self.probs)})')
        if self.distribution == 'bernoulli':
            for i, p in enumerate(self.probs):
                if not 0.0 <= p <= 1.0:
                    raise ConfigError('probs', f'{p!r} (arm {i}) is not a probability in '
                                               f'[0, 1]')


def initial_theta(config: BanditConfig, generator: np.random.Generator) -> np.ndarray:
    """theta from ``probs``, else drawn from ``generator`` (K draws)."""
    if config.probs:
        return np.array(config.probs, dtype=np.float64)
    if config.distribution == 'bernoulli':
        return generator.random(config.arms)
    return generator.standard_normal(config.arms)


class BanditArms:
    """The arms of R independent runs, run ``r`` drawing from ``generators[r]`` exactly as a
    :class:`BanditEnv` reset with that generator would (R = 1 inside the env). Any subset of
    runs may pull at a time (``pull_rows``): each run reads its own streams in order, so what
    it draws does not depend on the others nor on how they are batched."""

    def __init__(self, config: BanditConfig, generators: Sequence[np.random.Generator],
                 block: int = 1):
        self.config = config
        self.runs = len(generators)
        self.theta0 = np.stack([initial_theta(config, g) for g in generators]) if generators \
            else np.zeros((0, config.arms))
        noise = 'random' if config.distribution == 'bernoulli' else 'standard_normal'
        capacity = int(np.clip(max(block, (1 << 20) // max(self.runs, 1)), 16, 4096))
        self._noise = UniformTape(generators, capacity, noise)
        # Its own (spawned) stream, so drifting never shifts the reward draws.
        self._drift = UniformTape([g.spawn(1)[0] for g in generators],
                                  max(capacity, config.arms), 'standard_normal') \
            if config.drift > 0 else None
        self._all = np.arange(self.runs)
        self.theta = self.theta0.copy()
        self.pulls = np.zeros(self.runs, dtype=np.int64)
        self.cumulative_regret = np.zeros(self.runs)

    def restart(self, rows: np.ndarray | None = None) -> None:
        """A new episode on the same bandit: theta back to its initial values."""
        rows = self._all if rows is None else rows
        self.theta[rows] = self.theta0[rows]
        self.pulls[rows] = 0
        self.cumulative_regret[rows] = 0.0

    def pull(self, actions: np.ndarray):
        """One pull per run; returns (rewards, expected regret, optimal), each of shape (R,)."""
        return self.pull_rows(self._all, actions)

    def pull_rows(self, rows: np.ndarray, actions: np.ndarray):
        """One pull for each of ``rows`` (distinct runs); returns their (rewards, expected
        regret, optimal)."""
        theta = self.theta[rows]
        chosen = theta[np.arange(rows.shape[0]), actions]
        best = theta.max(axis=1)
        noise = self._noise.take(rows)[:, 0]
        if self.config.distribution == 'bernoulli':
            rewards = (noise < chosen).astype(np.float64)
        else:
            rewards = chosen + self.config.reward_std * noise
        regret = best - chosen
        self.cumulative_regret[rows] += regret
        if self._drift is not None:
            theta = theta + self.config.drift * self._drift.take(rows, self.config.arms)
            if self.config.distribution == 'bernoulli':
                np.clip(theta, 0.0, 1.0, out=theta)
            self.theta[rows] = theta
        self.pulls[rows] += 1
        return rewards, regret, chosen == best


class BanditEnv(gym.Env):
    """One K-armed bandit; ``BanditEnv(config)`` or ``gym.make('Bandit-v0', arms=..., ...)``."""

    metadata = {'render_modes': ['ansi']}

    def __init__(self, config: BanditConfig | None = None, render_mode: str | None = None,
                 **fields):
        if config is None:
            config = BanditConfig(**fields)
        elif fields:
            config = config.replace(**fields)
        self.config = config
        self.render_mode = render_mode
        self.observation_space = spaces.Discrete(1)
        self.action_space = spaces.Discrete(config.arms)
        self._arms: BanditArms | None = None
        self._last = None

    @property
    def theta(self) -> np.ndarray:
        """The arms' current values (for the env node and observers, never for the agent)."""
        if self._arms is None:
            raise gym.error.ResetNeeded('theta is set at the first reset')
        return self._arms.theta[0].copy()

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None or self._arms is None:
            self._arms = BanditArms(self.config, [self.np_random])
        else:
            self._arms.restart()
        self._last = None
        return 0, {}

    def step(self, action):
        if self._arms is None:
            raise gym.error.ResetNeeded('call reset before step')
        if not self.action_space.contains(action):
            raise ValueError(f'action {action!r} is not in {self.action_space}')
        rewards, regret, optimal = self._arms.pull(np.array([int(action)]))
        self._last = int(action), float(rewards[0])
        info = {'expected_regret': float(regret[0]),
                'cumulative_regret': float(self._arms.cumulative_regret[0]),
                'optimal': bool(optimal[0])}
        truncated = bool(self._arms.pulls[0] >= self.config.horizon)
        return 0, float(rewards[0]), False, truncated, info

    def render(self):
        if self.render_mode != 'ansi' or self._arms is None:
            return None
        pulled = '' if self._last is None else f'; pulled arm {self._last[0]}: {self._last[1]:g}'
        return (f'pull {self._arms.pulls[0]}/{self.config.horizon}, regret '
                f'{self._arms.cumulative_regret[0]:.3f}{pulled}')


def seeded_arms(config: BanditConfig, seeds: Sequence[int], block: int = 1) -> BanditArms:
    """R runs of the bandit, run r as a :class:`BanditEnv` reset with ``seeds[r]``."""
    return BanditArms(config, [seeding.np_random(int(s))[0] for s in seeds], block)


def make_bandit(config: BanditConfig) -> gym.Env:
    return gym.make(ENV_ID, **config.as_dict())


def make_bandit_vector(config: BanditConfig, num_envs: int):
    """The vector env the env node serves: env i is the bandit of seed + i."""
    return gym.make_vec(ENV_ID, num_envs=num_envs, **config.as_dict())


def describe(config: BanditConfig, env: gym.Env) -> dict:
    """The env part of the latched description; theta is left out: it is what is learned."""
    parameters = {k: v for k, v in config.as_dict().items() if k != 'probs'}
    return {
        'env_id': ENV_ID,
        'observation_space': {'type': 'Discrete', 'n': 1},
        'action_space': {'type': 'Discrete', 'n': int(config.arms)},
        'action_names': [f'arm {i}' for i in range(config.arms)],
        # null: unbounded (JSON has no infinity).
        'reward_range': [0.0, 1.0] if config.distribution == 'bernoulli' else [None, None],
        'parameters': parameters,
    }


if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point='rl_env_node.envs.bandit:BanditEnv',
                 vector_entry_point='rl_env_node.envs.bandit_vector:BanditVectorEnv')
