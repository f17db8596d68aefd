"""N K-armed bandits stepped together (a Gymnasium VectorEnv): env i is the ``Bandit-v0`` env
reset with seed + i, pull for pull (:class:`rl_env_node.envs.bandit.BanditArms` draws each
run's numbers from its own streams, whichever runs pull together).

Autoreset is ``SAME_STEP``: a run whose episode of ``horizon`` pulls ends starts the next
episode on the same bandit (theta back to its initial values) within that step; the step's
``info`` carries each row's expected regret, the episode's cumulative regret (before the
restart) and whether the pulled arm was optimal.
"""
from __future__ import annotations

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from rl_env_node.envs.bandit import BanditArms, BanditConfig


class BanditVectorEnv(VectorEnv):
    """``gym.make_vec('Bandit-v0', num_envs=N, arms=..., ...)`` or ``BanditVectorEnv(N, config)``."""

    metadata = {'autoreset_mode': AutoresetMode.SAME_STEP, 'render_modes': []}

    def __init__(self, num_envs: int = 1, config: BanditConfig | None = None, **fields):
        if config is None:
            fields.pop('max_episode_steps', None)   # gym.make_vec adds the spec's (none)
            config = BanditConfig(**fields)
        self.config = config
        self.num_envs = int(num_envs)
        self.single_observation_space = spaces.Discrete(1)
        self.single_action_space = spaces.Discrete(config.arms)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.arms: BanditArms | None = None
        self._all = np.arange(self.num_envs)
        self._zeros = np.zeros(self.num_envs, dtype=np.int64)

    @property
    def theta(self) -> np.ndarray:
        """(N, K): the arms' current values (for observers, never for the agent)."""
        if self.arms is None:
            raise RuntimeError('theta is set at the first reset')
        return self.arms.theta.copy()

    def reset(self, *, seed=None, options=None):
        """An int seed makes env i the bandit of seed + i (a list: one seed each); no seed
        restarts the episodes on the same bandits. ``options={'reset_mask': m}``: only those."""
        mask = None if not options else options.get('reset_mask')
        rows = self._all if mask is None else np.flatnonzero(np.asarray(mask, dtype=bool))
        if seed is not None or self.arms is None:
            if isinstance(seed, (int, np.integer)) or seed is None:
                seeds = [None if seed is None else int(seed) + i for i in range(self.num_envs)]
            else:
                seeds = list(seed)
            self.arms = BanditArms(self.config, [seeding.np_random(s)[0] for s in seeds])
        self.arms.restart(rows)
        return self._zeros.copy(), {}

    def step(self, actions):
        return self.step_rows(self._all, actions)

    def step_rows(self, rows: np.ndarray, actions: np.ndarray):
        if self.arms is None:
            raise RuntimeError('call reset before step')
        rows = np.asarray(rows, dtype=np.int64)
        actions = np.asarray(actions, dtype=np.int64)
        rewards, regret, optimal = self.arms.pull_rows(rows, actions)
        cumulative = self.arms.cumulative_regret[rows].copy()
        truncated = self.arms.pulls[rows] >= self.config.horizon
        terminated = np.zeros(rows.shape[0], dtype=bool)
        if truncated.any():
            self.arms.restart(rows[truncated])
        obs = np.zeros(rows.shape[0], dtype=np.int64)
        return obs, rewards, terminated, truncated, {
            'expected_regret': regret, 'cumulative_regret': cumulative, 'optimal': optimal,
            'final_obs': obs.copy(), '_final_obs': truncated}
