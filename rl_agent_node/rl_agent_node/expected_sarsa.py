"""Expected SARSA (van Seijen et al. 2009), batched: the target averages over the policy.

Q(s, a) <- Q(s, a) + alpha [r + gamma sum_a' pi(a' | s') Q(s', a') - Q(s, a)], pi the
epsilon-greedy policy the agent follows (with the current epsilon, maximal actions sharing the
greedy share equally), no bootstrap when s' is terminal. Averaging over the next action instead
of sampling it (SARSA) or maximising over it (Q-learning) takes the next action's randomness
out of the target; as epsilon decays the target tends to Q-learning's. A batch follows the
rule of ``tabular.py``, pi taken from the table and epsilon before the batch.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rl_agent_node.selection import epsilon_greedy_probabilities
from rl_agent_node.tabular import TabularConfig, TabularLearner, apply_in_row_order
from rl_core.batches import Transitions


@dataclass(frozen=True)
class ExpectedSarsaConfig(TabularConfig):
    """Expected SARSA has nothing beyond the tabular learners' parameters."""


class ExpectedSarsa(TabularLearner):
    kind = 'expected_sarsa'

    def learn(self, batch: Transitions) -> np.ndarray:
        """Learns from the batch; returns the targets y (one per row)."""
        q = self.q
        expected = (epsilon_greedy_probabilities(q, self.epsilon) * q).sum(axis=1)
        targets = batch.rewards + np.where(batch.terminated, 0.0,
                                           self.config.discount * expected.take(batch.next_states))
        index = batch.states * self.n_actions + batch.actions
        apply_in_row_order(q, index, targets, self.step_sizes(index))
        return targets
