"""Value iteration and policy iteration on an exact tabular model (the survey's section 3.3).

Both solve the Bellman equation  U(s) = R(s) + gamma max_a sum_s' T(s, a, s') U(s')  under one
of two reward conventions:

- ``env``: the environment's own rewards, collected on each move (FrozenLake: 1 on entering the
  goal); a terminal state's utility is 0, so U is the discounted chance of reaching the goal.
- ``survey``: the survey's state rewards (section 3.4, Figure 9): a terminal state's utility is
  its reward, +1 for a goal (a terminal state entered with positive reward) and -1 for a hole;
  every other state has R(s) = 0.

Greedy policies break ties by the first action (``TIE_TOLERANCE`` absorbs round-off), so value
and policy iteration name the same policy. Nothing here imports ROS.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rl_agent_node.finite_horizon import best_stationary_return, policy_return
from rl_agent_node.render import render_policy, render_values
from rl_core.config import ConfigError, ValidatedConfig, param
from rl_core.tabular_model import TabularModel

REWARD_CONVENTIONS = ('env', 'survey')
# Actions whose values differ by less than this (relative to the best, at least absolute)
# count as tied; the first of them wins.
TIE_TOLERANCE = 1e-9


@dataclass(frozen=True)
class PlanningConfig(ValidatedConfig):
    discount: float = param(0.999, 'Discount factor gamma of the planned utilities.',
                            low=0.0, high=1.0)
    reward_convention: str = param(
        'env', "env: the env's rewards, terminal utility 0; survey: the survey's state "
               'rewards, utility -1 for a hole, +1 for the goal, 0 reward elsewhere.',
        choices=REWARD_CONVENTIONS)
    max_iterations: int = param(100_000, 'Sweeps (value iteration) or improvement rounds '
                                          '(policy iteration) before planning gives up.',
                                low=1, high=10**9)


@dataclass(frozen=True)
class ValueIterationConfig(PlanningConfig):
    tolerance: float = param(1e-10, 'Value iteration stops once no utility changed by more '
                                    'than this in a sweep.', low=0.0, high=1.0, low_open=True)


@dataclass(frozen=True)
class PolicyIterationConfig(PlanningConfig):
    """Policy iteration evaluates each policy exactly (a linear solve): no tolerance."""


@dataclass(frozen=True)
class PlanningProblem:
    """A model under a reward convention: Q(s, a) = immediate[s, a] + gamma sum_s' T W(s'),
    with W(s') = U(s') for a live state and terminal_value[s'] for a terminal one."""
    transition: np.ndarray      # (S, A, S)
    immediate: np.ndarray       # (S, A) expected reward of taking a in s
    terminal: np.ndarray        # (S,) bool
    terminal_value: np.ndarray  # (S,) utility of each terminal state (0 for live ones)

    @property
    def n_states(self) -> int:
        return self.transition.shape[0]


def planning_problem(model: TabularModel, convention: str = 'env') -> PlanningProblem:
    terminal = np.asarray(model.terminal, dtype=bool)
    if convention == 'env':
        immediate = np.einsum('ijk,ijk->ij', model.transition, model.reward)
        terminal_value = np.zeros(model.n_states)
    elif convention == 'survey':
        immediate = np.zeros(model.transition.shape[:2])
        entered_rewarded = np.einsum('ijk->k', model.transition * (model.reward > 0)) > 0
        terminal_value = np.where(terminal, np.where(entered_rewarded, 1.0, -1.0), 0.0)
    else:
        raise ConfigError('reward_convention', f'{convention!r} is not one of '
                                               f'{", ".join(REWARD_CONVENTIONS)}')
    return PlanningProblem(model.transition, immediate, terminal, terminal_value)


@dataclass(frozen=True)
class Plan:
    values: np.ndarray   # (S,) utilities U(s); terminal states hold their terminal value
    q: np.ndarray        # (S, A) Q(s, a) under those utilities
    policy: np.ndarray   # (S,) greedy action, first index among ties
    iterations: int
    converged: bool


def backup(problem: PlanningProblem, values: np.ndarray, discount: float) -> np.ndarray:
    """Q(s, a) for utilities ``values``; a terminal state's row is its terminal value."""
    w = np.where(problem.terminal, problem.terminal_value, values)
    q = problem.immediate + discount * (problem.transition @ w)
    q[problem.terminal] = problem.terminal_value[problem.terminal, None]
    return q


def greedy(q: np.ndarray) -> np.ndarray:
    """First-index argmax per row, treating values within ``TIE_TOLERANCE`` as equal."""
    best = q.max(axis=1, keepdims=True)
    return np.argmax(q >= best - TIE_TOLERANCE * np.maximum(1.0, np.abs(best)), axis=1)


def evaluate_policy(problem: PlanningProblem, policy: np.ndarray,
                    discount: float) -> np.ndarray:
    """The exact utilities of a deterministic policy: one linear solve of
    (I - gamma T_pi) U = R_pi over the live states."""
    policy = np.asarray(policy, dtype=np.int64)
    live = np.flatnonzero(~problem.terminal)
    rows = problem.transition[live, policy[live]]                     # (L, S)
    b = problem.immediate[live, policy[live]] + discount * (
        rows[:, problem.terminal] @ problem.terminal_value[problem.terminal])
    a = np.eye(live.size) - discount * rows[:, live]
    try:
        u_live = np.linalg.solve(a, b)
        singular = not np.all(np.isfinite(u_live)) or np.linalg.cond(a) > 1e12
    except np.linalg.LinAlgError:
        singular = True
    if singular:
        raise ConfigError('discount', f'{discount} makes the linear solve singular: some '
                                      'policy never ends an episode; use a discount below 1')
    values = problem.terminal_value.copy()
    values[live] = u_live
    return values


class ValueIteration:
    """Synchronous sweeps U <- max_a Q(U) until no utility moves by ``tolerance``."""

    def __init__(self, config: ValueIterationConfig):
        self.config = config

    def plan(self, model: TabularModel) -> Plan:
        c = self.config
        problem = planning_problem(model, c.reward_convention)
        values = np.where(problem.terminal, problem.terminal_value, 0.0)
        converged = False
        for iteration in range(1, c.max_iterations + 1):
            new = backup(problem, values, c.discount).max(axis=1)
            delta = float(np.max(np.abs(new - values)))
            values = new
            if delta < c.tolerance:
                converged = True
                break
        q = backup(problem, values, c.discount)
        return Plan(values, q, greedy(q), iteration, converged)


class PolicyIteration:
    """Exact evaluation, greedy improvement, until the policy no longer changes."""

    def __init__(self, config: PolicyIterationConfig):
        self.config = config

    def plan(self, model: TabularModel) -> Plan:
        c = self.config
        problem = planning_problem(model, c.reward_convention)
        policy = np.zeros(problem.n_states, dtype=np.int64)  # start: the first action everywhere
        converged = False
        for iteration in range(1, c.max_iterations + 1):
            values = evaluate_policy(problem, policy, c.discount)
            q = backup(problem, values, c.discount)
            improved = greedy(q)
            # Keep the current action where it ties with the best: improving among equals
            # could cycle forever.
            best = q.max(axis=1)
            keep = q[np.arange(problem.n_states), policy] >= \
                best - TIE_TOLERANCE * np.maximum(1.0, np.abs(best))
            improved = np.where(keep, policy, improved)
            if np.array_equal(improved, policy):
                converged = True
                break
            policy = improved
        # Any greedy policy of the optimal Q is optimal: name the first-index one.
        return Plan(values, q, greedy(q), iteration, converged)


PLANNERS = {'value_iteration': (ValueIterationConfig, ValueIteration),
            'policy_iteration': (PolicyIterationConfig, PolicyIteration)}


class PlannedAgent:
    """A plan behind the agent node's algorithm interface: acts greedily, learns nothing."""

    needs_model = True
    per_row = False
    epsilon = None

    def __init__(self, config: PlanningConfig, plan: Plan, name: str = 'plan',
                 description: dict | None = None):
        self.config = config
        self.plan = plan
        self.name = self.kind = name
        self.description = description or {}
        self.q = plan.q
        self.policy = plan.policy

    def act(self, rows: np.ndarray, states: np.ndarray, explore: bool = True) -> np.ndarray:
        return self.policy.take(states)

    def learn(self, batch) -> None:
        """A plan learns nothing from experience."""

    def end_episodes(self, rows) -> None:
        pass

    def table(self) -> np.ndarray:
        return self.q

    def counts(self):
        return None

    def greedy_policy(self) -> np.ndarray:
        return self.policy.copy()

    def summary(self) -> str:
        """The utilities as a grid (as the survey's Figure 9) and the policy as arrows."""
        rows = self.description.get('map')
        c, p = self.config, self.plan
        head = (f'{self.name}: {p.iterations} iterations, '
                f'{"converged" if p.converged else "NOT converged"}, gamma {c.discount}, '
                f'{c.reward_convention} rewards')
        if not rows:
            return head + '\nutilities: ' + np.array2string(p.values, precision=6)
        names = self.description.get('action_names')
        return '\n'.join([head, 'utilities:', render_values(rows, p.values),
                          'greedy policy:', render_policy(rows, p.policy, names)])

    # --- persistence without pickle ------------------------------------------------------

    def state_dict(self) -> dict:
        return {'q': self.q.copy(), 'values': self.plan.values.copy(),
                'policy': self.policy.copy(), 'config': self.config.as_dict(),
                'algorithm': self.name}

    def load_state_dict(self, state: dict) -> None:
        if state['q'].shape != self.q.shape:
            raise ValueError(f'plan shape {state["q"].shape}, env needs {self.q.shape}')
        self.q = np.asarray(state['q'], dtype=np.float64)
        self.policy = np.asarray(state['policy'], dtype=np.int64)


def best_stationary(model: TabularModel, horizon: int) -> tuple[float, np.ndarray]:
    """The best stationary policy within ``horizon`` steps (its exact value, the policy), by
    the exact search started from the best of the policies planned with a few discounts (a
    good incumbent makes the search seconds instead of minutes on 8x8). Raises
    ``RuntimeError`` when the search is too large."""
    candidates = [ValueIteration(ValueIterationConfig(discount=g)).plan(model).policy
                  for g in (0.99, 0.995, 0.999)]
    incumbent = max(candidates, key=lambda p: policy_return(model, p, horizon))
    return best_stationary_return(model, horizon, incumbent=incumbent)
