"""Batches of rows as plain arrays: what the env and agent sides exchange, with no ROS.

A row is one environment of a batch. The contract's codecs (``rl_msgs_py.codec``) turn these
into messages and back; the pure code (environments' servers, algorithms, the rollout loop)
works on them directly.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Transitions:
    """Transitions of a batch step, one per row, in row order.

    ``rows`` are the agents' env rows (an agent following several env nodes numbers their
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
        rows = np.atleast_1d(np.asarray(rows, dtype=np.int64))
        n = rows.shape[0]

        def column(values, dtype):
            return np.broadcast_to(np.asarray(values, dtype=dtype), (n,)).copy()
        return cls(rows, column(states, np.int64), column(actions, np.int64),
                   column(rewards, np.float64), column(next_states, np.int64),
                   column(terminated, bool),
                   column(False if truncated is None else truncated, bool))

    def select(self, mask) -> 'Transitions':
        return Transitions(*(getattr(self, f)[mask] for f in self.__dataclass_fields__))
