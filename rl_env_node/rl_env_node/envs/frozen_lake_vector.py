"""N FrozenLake environments stepped together with array operations (a Gymnasium VectorEnv).

Gymnasium's ``FrozenLakeEnv`` draws one uniform from its ``np_random`` per step (which of the
listed outcomes of ``P[s][a]`` happens: ``argmax(cumsum(probs) > u)``) and one per reset (the
start state). This class keeps one such generator per env, seeded exactly as Gymnasium seeds
it, reads the same uniforms from a tape (``rl_core.random_streams.UniformTape``) and samples the
same outcome from a padded table of the same lists, so env i here is step for step env i of N
separate ``gym.make('FrozenLake-v1', ...)`` instances reset with seed + i. The step limit is
the ``TimeLimit`` wrapper's: truncated once ``max_episode_steps`` steps were taken.

Autoreset is Gymnasium's ``SAME_STEP`` mode: an env whose episode ends is reset within the same
step; ``step`` returns the new episode's first observation for it, and the final observation
in ``info['final_obs']`` (``info['_final_obs']`` marks which rows have one). So every episode's
last transition stays learnable and a batch never waits a step for its resets.

``step_rows(rows, actions)`` steps a subset of the envs (an agent that answered only some
rows); ``step(actions)`` is ``step_rows`` over all of them.
"""
from __future__ import annotations

import numpy as np
from gymnasium import spaces
from gymnasium.envs.toy_text.frozen_lake import FrozenLakeEnv
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from rl_core.random_streams import UniformTape


def tape_capacity(num_envs: int) -> int:
    """Uniforms buffered per env: deep for few envs, shallow for many (memory ~ N x this)."""
    # Refilling costs one generator call per env, so a deep tape amortises it: 32 MB at 4096.
    return int(np.clip((1 << 22) // max(num_envs, 1), 256, 4096))


class FrozenLakeVectorEnv(VectorEnv):
    """``gym.make_vec('rl_ros2/FrozenLake-v1', num_envs=N, map_name=..., is_slippery=...,
    max_episode_steps=...)`` or ``FrozenLakeVectorEnv(N, desc=[...])``."""

    metadata = {'autoreset_mode': AutoresetMode.SAME_STEP, 'render_modes': []}

    def __init__(self, num_envs: int = 1, desc=None, map_name: str = '4x4',
                 is_slippery: bool = True, max_episode_steps: int = 100, **kwargs):
        if max_episode_steps is None or int(max_episode_steps) < 1:
            raise ValueError(f'max_episode_steps must be a positive step limit, got '
                             f'{max_episode_steps!r}')
        self.base = FrozenLakeEnv(desc=desc, map_name=map_name, is_slippery=is_slippery,
                                  **kwargs)
        self.num_envs = int(num_envs)
        self.max_episode_steps = int(max_episode_steps)
        n_s, n_a = self.base.observation_space.n, self.base.action_space.n
        width = max(len(self.base.P[s][a]) for s in range(n_s) for a in range(n_a))
        # The outcome lists of P[s][a], padded with zero-probability copies of the last one:
        # a padded entry's cumulative probability equals its predecessor's, so it is never the
        # first to exceed u, and argmax over no True picks entry 0, as Gymnasium's does.
        probs = np.zeros((n_s, n_a, width))
        self._next = np.zeros((n_s, n_a, width), dtype=np.int64)
        self._reward = np.zeros((n_s, n_a, width))
        self._terminal = np.zeros((n_s, n_a, width), dtype=bool)
        for s in range(n_s):
            for a in range(n_a):
                outcomes = self.base.P[s][a]
                for j in range(width):
                    p, nxt, r, done = outcomes[min(j, len(outcomes) - 1)]
                    probs[s, a, j] = p if j < len(outcomes) else 0.0
                    self._next[s, a, j], self._reward[s, a, j] = nxt, r
                    self._terminal[s, a, j] = done
        # Flat over (state, action, outcome) so a step is a few 1-D takes (2-D fancy indexing
        # costs several times more); one column of cumulative probabilities per outcome.
        self._n_actions, self._width = n_a, width
        cumulative = np.cumsum(probs, axis=2).reshape(n_s * n_a, width)
        self._cumulative_columns = [np.ascontiguousarray(cumulative[:, j]) for j in range(width)]
        self._next = self._next.ravel()
        self._reward = self._reward.ravel()
        self._terminal = self._terminal.ravel()
        self._start_cumulative = np.cumsum(np.asarray(self.base.initial_state_distrib))

        self.single_observation_space = spaces.Discrete(n_s)
        self.single_action_space = spaces.Discrete(n_a)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.state = np.zeros(self.num_envs, dtype=np.int64)
        self.elapsed = np.zeros(self.num_envs, dtype=np.int64)
        self._tape: UniformTape | None = None
        self._all = np.arange(self.num_envs)

    # --- Gymnasium's vector API -----------------------------------------------------------

    def reset(self, *, seed=None, options=None):
        """Seeds as Gymnasium's vector envs do: an int seeds env i with seed + i, a list gives
        each env its own; ``options={'reset_mask': mask}`` resets only those envs."""
        mask = None if not options else options.get('reset_mask')
        rows = self._all if mask is None else np.flatnonzero(np.asarray(mask, dtype=bool))
        if self._tape is None:   # the first reset makes every env's generator
            self._tape = UniformTape(
                [seeding.np_random(s)[0] for s in self._seeds_for(seed, self._all)],
                tape_capacity(self.num_envs))
        elif seed is not None:
            self._tape.replace(rows, [seeding.np_random(s)[0]
                                      for s in self._seeds_for(seed, rows)])
        self._reset_rows(rows)
        return self.state.copy(), {}

    def step(self, actions):
        obs, reward, terminated, truncated, info = self.step_rows(self._all, actions)
        return obs, reward, terminated, truncated, info

    # --- stepping any subset of the envs ---------------------------------------------------

    def step_rows(self, rows: np.ndarray, actions: np.ndarray):
        """Steps envs ``rows`` (distinct) with ``actions``; the others do not move. Returns
        per row: observation (the new episode's first one where an episode ended), reward,
        terminated, truncated, and info with ``final_obs`` / ``_final_obs``."""
        if self._tape is None:
            raise RuntimeError('call reset before step')
        rows = np.asarray(rows, dtype=np.int64)
        actions = np.asarray(actions, dtype=np.int64)
        sa = self.state[rows] * self._n_actions + actions
        u = self._tape.take(rows)[:, 0]
        # argmax(cumsum > u): the first entry above u is preceded by those <= u; none above
        # (round-off just below 1) gives entry 0, as numpy's argmax of all-False does.
        outcome = np.zeros(rows.shape[0], dtype=np.int64)
        for column in self._cumulative_columns:
            outcome += column.take(sa) <= u
        outcome[outcome == self._width] = 0
        flat = sa * self._width + outcome
        nxt = self._next.take(flat)
        reward = self._reward.take(flat)
        terminated = self._terminal.take(flat)
        self.elapsed[rows] += 1
        truncated = self.elapsed[rows] >= self.max_episode_steps
        self.state[rows] = nxt
        ended = terminated | truncated
        final = nxt.copy()
        if ended.any():
            self._reset_rows(rows[ended])
        return (self.state[rows].copy(), reward, terminated, truncated,
                {'final_obs': final, '_final_obs': ended})

    def _reset_rows(self, rows: np.ndarray) -> None:
        if rows.size:
            u = self._tape.take(rows)[:, 0]
            self.state[rows] = np.argmax(self._start_cumulative[None, :] > u[:, None], axis=1)
            self.elapsed[rows] = 0

    def _seeds_for(self, seed, rows: np.ndarray) -> list:
        if seed is None:
            return [None] * len(rows)
        if isinstance(seed, (int, np.integer)):
            return [int(seed) + int(r) for r in rows]
        seeds = list(seed)
        if len(seeds) != len(rows):
            raise ValueError(f'{len(seeds)} seeds for {len(rows)} envs')
        return seeds
