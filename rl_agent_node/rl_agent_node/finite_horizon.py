"""Exact finite-horizon evaluation of a tabular model by backward induction.

"From the start" is from the model's start distribution (one state for FrozenLake and
CliffWalking, 300 for Taxi). With FrozenLake's rewards (1 on reaching the goal, else 0) the
expected return within ``horizon`` steps is the probability of reaching the goal before the
episode is truncated.
"""
from __future__ import annotations

import numpy as np

from rl_core.tabular_model import TabularModel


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
    return float(model.start_distribution @ value)


def policy_return(model: TabularModel, policy: np.ndarray, horizon: int) -> float:
    """The exact expected return from the start within ``horizon`` steps of a stationary
    deterministic ``policy`` (one action per state)."""
    policy = np.asarray(policy, dtype=np.int64)
    rows = np.arange(model.n_states)
    # The policy's chain once (S x S), then one matrix-vector product a step: an agent
    # evaluates its greedy policy this way every evaluate_every episodes while it trains.
    transition = model.transition[rows, policy]
    expected = np.einsum('ij,ij->i', transition, model.reward[rows, policy])
    continuing = transition * ~model.terminal[None, :]
    expected[model.terminal] = 0.0
    continuing[model.terminal] = 0.0
    value = np.zeros(model.n_states)
    for _ in range(horizon):
        value = expected + continuing @ value
    return float(model.start_distribution @ value)


def greedy_value(model: TabularModel, table: np.ndarray, horizon: int) -> float:
    """``policy_return`` of the first-index greedy policy of a Q-table (what an agent that
    breaks no ties would play)."""
    return policy_return(model, np.asarray(table).argmax(axis=1), horizon)


# --- the best stationary policy within a step limit -------------------------------------------

def _sparse(model: TabularModel):
    """Outcome lists: next state, probability and expected reward per (state, action)."""
    n_s, n_a = model.n_states, model.n_actions
    width = max(1, int((model.transition > 0).sum(axis=2).max()))
    nxt = np.zeros((n_s, n_a, width), dtype=np.int64)
    prob = np.zeros((n_s, n_a, width))
    for s in range(n_s):
        for a in range(n_a):
            idx = np.flatnonzero(model.transition[s, a] > 0)
            nxt[s, a, :idx.size] = idx
            prob[s, a, :idx.size] = model.transition[s, a, idx]
    expected = np.einsum('ijk,ijk->ij', model.transition, model.reward)
    return nxt, prob, expected


def stationary_returns(model: TabularModel, policies: np.ndarray, horizon: int) -> np.ndarray:
    """``policy_return`` of many stationary policies at once: ``policies`` is (B, S)."""
    policies = np.atleast_2d(np.asarray(policies, dtype=np.int64))
    nxt, prob, expected = _sparse(model)
    live = np.flatnonzero(~model.terminal)
    acts = policies[:, live]                                   # (B, L)
    n_b, width = acts.shape[0], nxt.shape[2]
    next_states = nxt[live[None, :], acts].reshape(n_b, -1)    # (B, L*K)
    probs = prob[live[None, :], acts]                          # (B, L, K)
    rewards = expected[live[None, :], acts]                    # (B, L)
    value = np.zeros((n_b, model.n_states))                    # terminal states stay 0
    for _ in range(horizon):
        ahead = np.take_along_axis(value, next_states, axis=1).reshape(n_b, live.size, width)
        value[:, live] = rewards + (probs * ahead).sum(axis=2)
    return value @ model.start_distribution


def _distinct_actions(model: TabularModel, state: int) -> list[int]:
    """Actions of ``state`` whose outcomes differ (a wall makes some moves identical)."""
    kept = []
    for a in range(model.n_actions):
        if not any(np.array_equal(model.transition[state, a], model.transition[state, b])
                   and np.array_equal(model.reward[state, a], model.reward[state, b])
                   for b in kept):
            kept.append(a)
    return kept


def _bounds(model: TabularModel, allowed: np.ndarray, horizon: int) -> np.ndarray:
    """Upper bounds for a batch of partial policies: ``allowed`` (B, S, A) marks the actions
    each state may still take; the bound lets every state pick among them step by step
    (time-dependently), which no stationary completion can beat."""
    expected = np.einsum('ijk,ijk->ij', model.transition, model.reward)
    value = np.zeros((allowed.shape[0], model.n_states))
    for _ in range(horizon):
        continuation = np.where(model.terminal, 0.0, value)
        q = expected + np.einsum('sak,bk->bsa', model.transition, continuation)
        value = np.where(allowed, q, -np.inf).max(axis=2)
        value[:, model.terminal] = 0.0
    return value @ model.start_distribution


def best_stationary_return(model: TabularModel, horizon: int, incumbent=None,
                           max_nodes: int = 100_000) -> tuple[float, np.ndarray]:
    """The best return within ``horizon`` over ALL stationary deterministic policies, and a
    policy reaching it, by branch and bound: states are fixed one at a time (most visited
    first), and a branch is cut when even a time-dependent completion (``_bounds``) cannot
    beat the best policy found. Exact; ``incumbent`` (say the planned policy) only speeds it
    up. Raises ``RuntimeError`` past ``max_nodes`` search nodes."""
    live = np.flatnonzero(~model.terminal)
    choices = {int(s): _distinct_actions(model, s) for s in live}
    if incumbent is None:
        incumbent = np.zeros(model.n_states, dtype=np.int64)
    _, best_policy, _ = improve_stationary(model, incumbent, horizon)
    best = float(stationary_returns(model, best_policy, horizon)[0])
    # Branch first on the states the incumbent visits most: their choice matters most.
    step = model.transition[np.arange(model.n_states), best_policy]
    step[model.terminal] = 0.0
    occupancy, visits = model.start_distribution.copy(), np.zeros(model.n_states)
    for _ in range(horizon):
        visits += occupancy
        occupancy = occupancy @ step
    order = [s for s in sorted(choices, key=lambda s: -visits[s]) if len(choices[s]) > 1]
    root = np.zeros((model.n_states, model.n_actions), dtype=bool)
    for s, acts in choices.items():
        root[s, acts] = True
    root[model.terminal, 0] = True
    nodes = 0

    def search(depth: int, allowed: np.ndarray) -> None:
        nonlocal best, best_policy, nodes
        nodes += 1
        if nodes > max_nodes:
            raise RuntimeError(f'branch and bound passed max_nodes {max_nodes}')
        if depth == len(order):
            policy = allowed.argmax(axis=1)
            value = float(stationary_returns(model, policy, horizon)[0])
            if value > best + 1e-12:
                best, best_policy = value, policy
            return
        s = order[depth]
        children = np.repeat(allowed[None], len(choices[s]), axis=0)
        for i, a in enumerate(choices[s]):
            children[i, s] = False
            children[i, s, a] = True
        bounds = _bounds(model, children, horizon)
        for i in np.argsort(-bounds, kind='stable'):
            if bounds[i] <= best + 1e-12:
                break
            search(depth + 1, children[i])

    search(0, root)
    return best, np.asarray(best_policy, dtype=np.int64)


def improve_stationary(model: TabularModel, policy: np.ndarray,
                       horizon: int) -> tuple[float, np.ndarray, int]:
    """Local search from ``policy``: switch the one state's action that helps most, until no
    single switch raises the return within ``horizon``. Returns (return, policy, switches);
    zero switches proves ``policy`` locally optimal among stationary policies."""
    policy = np.asarray(policy, dtype=np.int64).copy()
    live = np.flatnonzero(~model.terminal)
    current = float(stationary_returns(model, policy, horizon)[0])
    switches = 0
    while True:
        candidates = []
        for s in live:
            for a in _distinct_actions(model, s):
                if not np.array_equal(model.transition[s, a], model.transition[s, policy[s]]):
                    p = policy.copy()
                    p[s] = a
                    candidates.append(p)
        if not candidates:
            return current, policy, switches
        returns = stationary_returns(model, np.array(candidates), horizon)
        i = int(np.argmax(returns))
        if returns[i] <= current + 1e-12:
            return current, policy, switches
        current, policy = float(returns[i]), candidates[i]
        switches += 1
