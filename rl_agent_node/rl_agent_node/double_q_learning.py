"""Double Q-learning (van Hasselt 2010), batched: two tables, each bootstrapping from the other.

Per transition a fair coin picks the table to update. Heads:

    A(s, a) <- A(s, a) + alpha [r + gamma B(s', a*) - A(s, a)],   a* = argmax_a' A(s', a'),

tails the same with A and B swapped; no bootstrap when s' is terminal (``terminated``). Q-learning
takes max_a' Q(s', a') of one table, which over-estimates when the estimates are noisy (the
max of noisy values is biased up); here the action is chosen by one table and valued by the
other, independent one. When A(s', .) has several maximal actions, B's values of them are
averaged: the expectation of a uniform tie-break, with no draw.

The agent acts epsilon-greedily on A + B; the published table is (A + B) / 2. The coin comes
from the learner's own generator, one uniform per row of every batch whatever the batch holds,
so batched and single runs, in process and through the nodes, draw the same stream. Each table
counts its own visits (the visits schedule's n(s, a) is the number of updates of that table's
entry); the two batches of rows, one per table, follow the batch rule of ``tabular.py``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rl_agent_node.tabular import TabularConfig, TabularLearner, apply_in_row_order
from rl_core.batches import Transitions


@dataclass(frozen=True)
class DoubleQLearningConfig(TabularConfig):
    """Double Q-learning has nothing beyond the tabular learners' parameters."""


def value_of_greedy(chooser: np.ndarray, valuer: np.ndarray) -> np.ndarray:
    """Per state: ``valuer``'s mean value over ``chooser``'s maximal actions."""
    best = chooser == chooser.max(axis=1, keepdims=True)
    return (best * valuer).sum(axis=1) / best.sum(axis=1)


class DoubleQLearning(TabularLearner):
    kind = 'double_q_learning'
    table_names = ('a', 'b')

    def __init__(self, config, n_states: int, n_actions: int,
                 seed: int | np.random.Generator = 0):
        super().__init__(config, n_states, n_actions, seed)
        self.table_visits = {name: np.zeros_like(self.visits) for name in self.table_names}

    def acting_table(self) -> np.ndarray:
        return self.tables['a'] + self.tables['b']

    def table(self) -> np.ndarray:
        return 0.5 * self.acting_table()

    @property
    def q(self) -> np.ndarray:
        """The published estimate (A + B) / 2 (a copy: update A and B, not this)."""
        return self.table()

    def learn(self, batch: Transitions) -> np.ndarray:
        """Learns from the batch; returns the targets y (one per row, of the table each row
        updated)."""
        heads = self.rng.random(len(batch)) < 0.5
        a, b = self.tables['a'], self.tables['b']
        ahead = {'a': value_of_greedy(a, b), 'b': value_of_greedy(b, a)}
        targets = np.empty(len(batch))
        index = batch.states * self.n_actions + batch.actions
        for name, rows in (('a', heads), ('b', ~heads)):
            if not rows.any():
                continue
            bootstrap = ahead[name].take(batch.next_states[rows])
            y = batch.rewards[rows] + np.where(batch.terminated[rows], 0.0,
                                               self.config.discount * bootstrap)
            targets[rows] = y
            apply_in_row_order(self.tables[name], index[rows], y,
                               self.step_sizes(index[rows], self.table_visits[name]))
        self.visits = self.table_visits['a'] + self.table_visits['b']
        return targets

    def state_dict(self) -> dict:
        state = super().state_dict()
        state.update({f'visits_{name}': v.copy() for name, v in self.table_visits.items()})
        return state

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        for name in self.table_names:
            visits = state.get(f'visits_{name}')
            if visits is None:
                raise ValueError(f'no visit counts of table {name!r} in the saved state')
            if visits.shape != (self.n_states, self.n_actions):
                raise ValueError(f'visit counts of shape {visits.shape}, the env needs '
                                 f'{(self.n_states, self.n_actions)}')
            self.table_visits[name] = np.asarray(visits, dtype=np.int64).copy()
        self.visits = self.table_visits['a'] + self.table_visits['b']
