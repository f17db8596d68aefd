"""Tabular Q-learning, the survey's Algorithm 2, with epsilon-greedy selection, batched.

Q(s, a) <- (1 - alpha) Q(s, a) + alpha [r + gamma max_a' Q(s', a')], where the bootstrap term
is dropped when s' is terminal (Gymnasium ``terminated``) but kept when the episode was only
truncated by the step limit. A batch of transitions is applied in row order with targets from
the table before the batch (``tabular.py``); alpha follows ``learning_rate_schedule``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rl_agent_node.selection import argmax_random_tie  # noqa: F401  (part of the API)
from rl_agent_node.tabular import TabularConfig, TabularLearner, apply_in_row_order
from rl_core.batches import Transitions


@dataclass(frozen=True)
class QLearningConfig(TabularConfig):
    """Q-learning has nothing beyond the tabular learners' parameters."""


class QLearning(TabularLearner):
    """A Q-table agent. All randomness comes from the one generator derived from its seed."""

    kind = 'q_learning'

    def learn(self, batch: Transitions) -> np.ndarray:
        """Learns from the batch; returns the targets y (one per row)."""
        q = self.q
        ahead = q.max(axis=1).take(batch.next_states)
        targets = batch.rewards + np.where(batch.terminated, 0.0,
                                           self.config.discount * ahead)
        index = batch.states * self.n_actions + batch.actions
        apply_in_row_order(q, index, targets, self.step_sizes(index))
        return targets

