"""Tabular Q-learning, the survey's Algorithm 2, with epsilon-greedy selection.

Q(s, a) <- (1 - alpha) Q(s, a) + alpha [r + gamma max_a' Q(s', a')], where the bootstrap term
is dropped when s' is terminal (Gymnasium ``terminated``) but kept when the episode was only
truncated by the step limit.
"""
from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from rl_core.config import ValidatedConfig, param

SAVE_FORMAT_VERSION = 1


@dataclass(frozen=True)
class QLearningConfig(ValidatedConfig):
    learning_rate: float = param(0.1, 'Learning rate alpha of the Q update.',
                                 low=0.0, high=1.0, low_open=True)
    learning_rate_decay: float = param(
        1.0, 'Factor applied to alpha after every training episode (1 keeps it constant).',
        low=0.0, high=1.0, low_open=True)
    learning_rate_min: float = param(0.01, 'Floor of the decayed learning rate.',
                                     low=0.0, high=1.0)
    discount: float = param(0.99, 'Discount factor gamma.', low=0.0, high=1.0)
    initial_value: float = param(0.0, 'Initial value beta of every Q(s, a); large values '
                                      'are optimistic and encourage exploration.',
                                 low=-1e6, high=1e6)
    epsilon: float = param(1.0, 'Exploration rate epsilon at the start of training.',
                           low=0.0, high=1.0)
    epsilon_decay: float = param(0.999, 'Factor applied to epsilon after every training '
                                        'episode (1 keeps it constant).',
                                 low=0.0, high=1.0, low_open=True)
    epsilon_min: float = param(0.01, 'Floor of the decayed epsilon.', low=0.0, high=1.0)


def argmax_random_tie(values: np.ndarray, rng: np.random.Generator) -> int:
    """The index of the largest value, ties broken uniformly with ``rng``."""
    best = np.flatnonzero(values == values.max())
    return int(best[0]) if best.size == 1 else int(rng.choice(best))


class QLearning:
    """A Q-table agent. All randomness comes from the one ``rng`` it is given."""

    def __init__(self, config: QLearningConfig, n_states: int, n_actions: int,
                 rng: np.random.Generator):
        self.config = config
        self.rng = rng
        self.q = np.full((n_states, n_actions), config.initial_value, dtype=np.float64)
        self.epsilon = config.epsilon
        self.learning_rate = config.learning_rate
        self.episodes = 0

    def select_action(self, state: int, explore: bool = True) -> int:
        if explore and self.epsilon > 0.0 and self.rng.random() < self.epsilon:
            return int(self.rng.integers(self.q.shape[1]))
        return argmax_random_tie(self.q[state], self.rng)

    def update(self, state: int, action: int, reward: float, next_state: int,
               terminated: bool) -> float:
        """One Q update; returns the TD error."""
        bootstrap = 0.0 if terminated else self.config.discount * float(self.q[next_state].max())
        td_error = reward + bootstrap - self.q[state, action]
        self.q[state, action] += self.learning_rate * td_error
        return float(td_error)

    def end_episode(self) -> None:
        """Decays epsilon and alpha after a training episode."""
        c = self.config
        self.episodes += 1
        self.epsilon = max(c.epsilon_min, self.epsilon * c.epsilon_decay)
        self.learning_rate = max(c.learning_rate_min, self.learning_rate * c.learning_rate_decay)

    def greedy_policy(self) -> np.ndarray:
        """First-index argmax per state (deterministic, for display and exact evaluation)."""
        return self.q.argmax(axis=1)

    # --- persistence without pickle ------------------------------------------------------

    def save(self, path: str) -> None:
        np.savez(path, format_version=np.int64(SAVE_FORMAT_VERSION), q=self.q,
                 epsilon=np.float64(self.epsilon),
                 learning_rate=np.float64(self.learning_rate),
                 episodes=np.int64(self.episodes),
                 config=np.array(json.dumps(self.config.as_dict())))

    def load(self, path: str) -> None:
        with np.load(path, allow_pickle=False) as data:
            version = int(data['format_version'])
            if version != SAVE_FORMAT_VERSION:
                raise ValueError(f'{path}: Q-table format {version}, '
                                 f'this build reads {SAVE_FORMAT_VERSION}')
            q = data['q']
            if q.shape != self.q.shape:
                raise ValueError(f'{path}: Q-table shape {q.shape}, env needs {self.q.shape}')
            self.q = q.astype(np.float64)
            self.epsilon = float(data['epsilon'])
            self.learning_rate = float(data['learning_rate'])
            self.episodes = int(data['episodes'])
