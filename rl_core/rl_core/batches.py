"""Batches of rows as plain arrays: what the env and agent sides exchange, with no ROS.

A row is one environment of a batch. The contract's codecs (``rl_msgs_py.codec``) turn these
into messages and back; the pure code (the env and agent servers, the algorithms, the rollout
loop) works on them directly. Every stream batch names the env run its rows belong to
(``run_id``) and its sender's batch counter (``batch``); an action batch also the agent that
sent it (``agent_id``).
"""
from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np


def _column(values, n: int, dtype) -> np.ndarray:
    return np.broadcast_to(np.asarray(values, dtype=dtype), (n,)).copy()


def _rows(env_index) -> np.ndarray:
    return np.atleast_1d(np.asarray(env_index, dtype=np.int64))


@dataclass(frozen=True)
class StateBatch:
    env_index: np.ndarray     # (n,) int64
    episode_id: np.ndarray    # (n,) int64
    step_id: np.ndarray       # (n,) int64
    observation: np.ndarray   # (n, observation_size) float64
    run_id: int = 0
    batch: int = 0

    def __len__(self) -> int:
        return int(self.env_index.shape[0])

    def select(self, mask) -> 'StateBatch':
        return replace(self, env_index=self.env_index[mask], episode_id=self.episode_id[mask],
                       step_id=self.step_id[mask], observation=self.observation[mask])


@dataclass(frozen=True)
class RewardBatch:
    env_index: np.ndarray
    episode_id: np.ndarray
    step_id: np.ndarray
    reward: np.ndarray        # (n,) float64
    terminated: np.ndarray    # (n,) bool
    truncated: np.ndarray     # (n,) bool
    run_id: int = 0
    batch: int = 0

    def __len__(self) -> int:
        return int(self.env_index.shape[0])


@dataclass(frozen=True)
class ActionBatch:
    env_index: np.ndarray
    episode_id: np.ndarray
    step_id: np.ndarray
    action: np.ndarray        # (n,) int64 (or float64), (n, k) for k values per row
    run_id: int = 0
    batch: int = 0
    agent_id: int = 0

    def __len__(self) -> int:
        return int(self.env_index.shape[0])


@dataclass(frozen=True)
class RegretBatch:
    env_index: np.ndarray
    episode_id: np.ndarray
    step_id: np.ndarray
    expected_regret: np.ndarray    # (n,) float64, theta* - theta_a of the pull into step_id
    cumulative_regret: np.ndarray  # (n,) float64, its sum over the episode so far
    optimal: np.ndarray            # (n,) bool, the pulled arm was an optimal one
    run_id: int = 0
    batch: int = 0


def make_state_batch(env_index, episode_id, step_id, observation, run_id: int = 0,
                     batch: int = 0) -> StateBatch:
    env_index = _rows(env_index)
    n = env_index.shape[0]
    obs = np.asarray(observation, dtype=np.float64)
    obs = obs.reshape(n, -1) if n else obs.reshape(0, obs.shape[-1] if obs.ndim == 2 else 1)
    return StateBatch(env_index, _column(episode_id, n, np.int64),
                      _column(step_id, n, np.int64), obs, int(run_id), int(batch))


def make_reward_batch(env_index, episode_id, step_id, reward, terminated, truncated,
                      run_id: int = 0, batch: int = 0) -> RewardBatch:
    env_index = _rows(env_index)
    n = env_index.shape[0]
    return RewardBatch(env_index, _column(episode_id, n, np.int64), _column(step_id, n, np.int64),
                       _column(reward, n, np.float64), _column(terminated, n, bool),
                       _column(truncated, n, bool), int(run_id), int(batch))


def make_action_batch(env_index, episode_id, step_id, action, run_id: int = 0, batch: int = 0,
                      agent_id: int = 0) -> ActionBatch:
    env_index = _rows(env_index)
    n = env_index.shape[0]
    # Integers stay int64 (`action`), floats float64 (`continuous_action`); a 2-D action is
    # one row of several values per env (contract v3).
    values = np.asarray(action)
    dtype = np.float64 if values.dtype.kind == 'f' else np.int64
    action = np.array(values, dtype=dtype).reshape(n, values.shape[1]) if values.ndim == 2 \
        else _column(values, n, dtype)
    return ActionBatch(env_index, _column(episode_id, n, np.int64),
                       _column(step_id, n, np.int64), action,
                       int(run_id), int(batch), int(agent_id))


def make_regret_batch(env_index, episode_id, step_id, expected_regret, cumulative_regret,
                      optimal, run_id: int = 0, batch: int = 0) -> RegretBatch:
    env_index = _rows(env_index)
    n = env_index.shape[0]
    return RegretBatch(env_index, _column(episode_id, n, np.int64), _column(step_id, n, np.int64),
                       _column(expected_regret, n, np.float64),
                       _column(cumulative_regret, n, np.float64), _column(optimal, n, bool),
                       int(run_id), int(batch))


def batches_equal(a, b) -> bool:
    """Field by field (arrays compared exactly); for tests and replays."""
    if type(a) is not type(b):
        return False
    for f in fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            if not np.array_equal(x, y):
                return False
        elif x != y:
            return False
    return True


@dataclass(frozen=True)
class Transitions:
    """Transitions of a batch step, one per row, in row order.

    ``rows`` are the agent's env rows (an agent following several env nodes numbers their
    rows one after the other). ``next_states`` of a row whose episode ended is the final state
    (bootstrap from it when only ``truncated``); the next episode's first state comes apart.
    """
    rows: np.ndarray          # (n,) int64
    states: np.ndarray        # (n,) int64
    actions: np.ndarray       # (n,) int64
    rewards: np.ndarray       # (n,) float64
    next_states: np.ndarray   # (n,) int64
    terminated: np.ndarray    # (n,) bool
    truncated: np.ndarray     # (n,) bool

    def __len__(self) -> int:
        return int(self.rows.shape[0])

    @classmethod
    def of(cls, rows, states, actions, rewards, next_states, terminated, truncated=None):
        rows = _rows(rows)
        n = rows.shape[0]
        return cls(rows, _column(states, n, np.int64), _column(actions, n, np.int64),
                   _column(rewards, n, np.float64), _column(next_states, n, np.int64),
                   _column(terminated, n, bool),
                   _column(False if truncated is None else truncated, n, bool))

    def select(self, mask) -> 'Transitions':
        return Transitions(*(getattr(self, f.name)[mask] for f in fields(self)))
