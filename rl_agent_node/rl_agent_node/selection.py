"""Choosing actions from values, for a batch of rows at once: ties broken uniformly at random.

Every chooser draws a fixed number of uniforms per row whatever it decides, so the random
stream a run consumes does not depend on the values it sees (what lets batched runs and single
runs, in-process and through the nodes, stay on the same streams).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rl_core.config import ValidatedConfig, param


@dataclass(frozen=True)
class EpsilonGreedyConfig(ValidatedConfig):
    """Exploration parameters of every epsilon-greedy learner (same names, docs, ranges)."""
    epsilon: float = param(1.0, 'Exploration rate epsilon at the start of training (may be '
                                'changed while running: the decay restarts from it).',
                           low=0.0, high=1.0, runtime=True)
    epsilon_decay: float = param(0.999, 'Factor applied to epsilon after every training '
                                        'episode (1 keeps it constant).',
                                 low=0.0, high=1.0, low_open=True)
    epsilon_min: float = param(0.01, 'Floor of the decayed epsilon.', low=0.0, high=1.0)


def pick(candidates: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Per row, the floor(u * n)-th of its n True entries: uniform among the candidates."""
    n = candidates.sum(axis=1)
    k = np.minimum((u * n).astype(np.int64), n - 1)
    return np.argmax(np.cumsum(candidates, axis=1) > k[:, None], axis=1)


def ranked_maxima(table: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row of ``table`` (states x actions): its maximal actions in index order, padded
    (states x actions), and how many there are. Per-state work on the small table, then one
    take per batch row: numpy reduces a (n, 4) array along its short axis slowly."""
    best = table == table.max(axis=1, keepdims=True)
    return np.argsort(~best, axis=1, kind='stable'), best.sum(axis=1)


def greedy(table: np.ndarray, states: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Per row: a maximal action of ``table[states[row]]``, ties broken with ``u`` (n,)."""
    order, count = ranked_maxima(table)
    n = count.take(states)
    k = np.minimum((u * n).astype(np.int64), n - 1)
    return order.reshape(-1).take(states * table.shape[1] + k)


def epsilon_greedy(table: np.ndarray, states: np.ndarray, epsilon: float,
                   u: np.ndarray) -> np.ndarray:
    """Per row: with probability epsilon a uniformly random action (u[:, 0] < epsilon picks
    it by u[:, 1]), else a greedy one (ties by u[:, 1]). ``u`` is (n, 2)."""
    choice = greedy(table, states, u[:, 1])
    if epsilon > 0.0:
        n_actions = table.shape[1]
        explore = u[:, 0] < epsilon
        if explore.any():
            random_action = np.minimum((u[:, 1] * n_actions).astype(np.int64), n_actions - 1)
            choice = np.where(explore, random_action, choice)
    return choice


def epsilon_greedy_probabilities(table: np.ndarray, epsilon: float) -> np.ndarray:
    """The policy :func:`epsilon_greedy` follows in every state (states x actions): epsilon / A
    on every action plus (1 - epsilon) shared equally by the maximal ones."""
    best = table == table.max(axis=1, keepdims=True)
    n_actions = table.shape[1]
    return epsilon / n_actions + (1.0 - epsilon) * best / best.sum(axis=1, keepdims=True)


def argmax_random_tie(values: np.ndarray, rng: np.random.Generator) -> int:
    """The index of the largest of ``values``, ties broken uniformly with one draw of ``rng``."""
    return int(greedy(np.asarray(values, dtype=np.float64)[None, :], np.zeros(1, np.int64),
                      rng.random(1))[0])


def sample_categorical(probabilities: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Per row, the first action whose cumulative probability exceeds ``u`` (n,) (capped
    against rounding of the last cumulative sum below 1): one uniform per row."""
    picked = (probabilities.cumsum(axis=1) <= u[:, None]).sum(axis=1)
    return np.minimum(picked, probabilities.shape[1] - 1)
