"""Exact finite-horizon evaluation of a tabular model by backward induction.

With FrozenLake's rewards (1 on reaching the goal, else 0) the expected return within ``horizon``
steps is the probability of reaching the goal before the episode is truncated.
"""
from __future__ import annotations

import numpy as np

from rl_msgs_py.tabular_model import TabularModel


def _backup(model: TabularModel, value: np.ndarray) -> np.ndarray:
    """Q[s, a] = sum_s' T[s,a,s'] (R[s,a,s'] + V[s'] if s' is not terminal)."""
    continuation = np.where(model.terminal, 0.0, value)
    q = np.einsum('ijk,ijk->ij', model.transition, model.reward) + model.transition @ continuation
    q[model.terminal] = 0.0
    return q


def optimal_return(model: TabularModel, horizon: int) -> float:
    """The best expected return from the start within ``horizon`` steps, over all policies
    (the optimum may depend on the steps left, so it bounds every stationary policy)."""
    value = np.zeros(model.n_states)
    for _ in range(horizon):
        value = _backup(model, value).max(axis=1)
    return float(value[model.start])


def policy_return(model: TabularModel, policy: np.ndarray, horizon: int) -> float:
    """The exact expected return from the start within ``horizon`` steps of a stationary
    deterministic ``policy`` (one action per state)."""
    policy = np.asarray(policy, dtype=np.int64)
    value = np.zeros(model.n_states)
    rows = np.arange(model.n_states)
    for _ in range(horizon):
        value = _backup(model, value)[rows, policy]
    return float(value[model.start])
