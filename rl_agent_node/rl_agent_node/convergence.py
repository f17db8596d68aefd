"""When to stop training: a rule over the exact values of the greedy policy, and the best
policy seen so far.

The agent evaluates its greedy policy exactly (on the env's model) every ``evaluate_every``
training episodes and hands the value to :meth:`ConvergenceRule.observe`, which says whether to
stop and why:

* ``converged``: the last ``patience`` evaluations in a row were all within ``tolerance`` of
  the optimum (value >= (1 - tolerance) x optimum). One lucky evaluation does not stop it; a
  learner that settles does. A learner that is within tolerance on a fraction p of its
  evaluations, independently, passes by luck with probability about p^patience per try.
* ``plateau``: the best value has not risen by more than ``plateau_delta`` for
  ``plateau_patience`` evaluations: a learner that never settles (or whose optimum is not
  known) stops anyway, and the best policy it had is kept.
* ``budget``: the agent's ``train_episodes`` were done (its one training budget).

None of the first two before ``min_train_episodes``, nor with ``stop_rule`` ``none`` (which
still keeps the best policy and stops at the budget). Decisions depend only on the sequence of
(training episodes, value) observed, never on time. The rule keeps the best greedy policy it was
shown (``best_value``, ``best_table``, ``best_episodes``; the first of equal values) apart
from the last one: evaluations are exact, so the best one is really the best policy seen.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import numpy as np

from rl_agent_node.finite_horizon import greedy_value
from rl_agent_node.planning import best_stationary
from rl_core.config import ConfigError, ValidatedConfig, param

STOP_RULES = ('none', 'converged')
REASONS = ('converged', 'plateau', 'budget')


@dataclass(frozen=True)
class ConvergenceConfig(ValidatedConfig):
    stop_rule: str = param(
        'none', 'none: train for train_episodes; converged: evaluate the greedy policy exactly '
                'on the env\'s model every evaluate_every training episodes, stop training when '
                'it has converged, stopped improving or train_episodes were done, and act with '
                'the best greedy policy seen.', choices=STOP_RULES)
    evaluate_every: int = param(100, 'Training episodes between two exact evaluations of the '
                                     'greedy policy.', low=1, high=10**9)
    stop_tolerance: float = param(0.01, 'Converged means value >= (1 - stop_tolerance) x '
                                        'the optimum (stop_optimum).', low=0.0, high=1.0)
    stop_patience: int = param(5, 'Evaluations in a row within stop_tolerance that make '
                                  'convergence.', low=1, high=10**6)
    stop_optimum: float = param(
        0.0, 'The value to converge to; 0: the best stationary policy\'s exact value within the '
             'env\'s step limit, computed from the env\'s model when the env is found.',
        low=0.0, high=1e12)
    plateau_patience: int = param(
        100, 'Evaluations without a new best (by more than plateau_delta) that make a plateau; '
            '0: no plateau test.', low=0, high=10**6)
    plateau_delta: float = param(0.001, 'A rise of the best value by at most this much is no '
                                        'progress for the plateau test.', low=0.0, high=1.0)
    min_train_episodes: int = param(1000, 'Training episodes before convergence or a plateau '
                                          'may stop training.', low=0, high=10**9)


@dataclass(frozen=True)
class Decision:
    stop: bool
    reason: str = ''      # one of REASONS when stop


CONTINUE = Decision(False)


class ConvergenceRule:
    """Feeds on (training episodes done, exact greedy value, table) every ``evaluate_every``
    training episodes; ``optimum`` is the value to converge to (None: only the plateau and
    the budget can stop it), ``budget`` the training episodes after which it stops in any
    case (0: none)."""

    def __init__(self, config: ConvergenceConfig, optimum: float | None, budget: int = 0):
        if budget and budget < config.min_train_episodes:
            raise ConfigError('train_episodes', f'{budget} is below min_train_episodes '
                                                f'{config.min_train_episodes}')
        self.config = config
        self.optimum = None if optimum is None else float(optimum)
        self.budget = int(budget)
        self.evaluations = 0
        self.streak = 0              # evaluations in a row within tolerance, up to the last
        self.since_progress = 0      # evaluations since the best rose by > plateau_delta
        self.progress_value = -np.inf
        self.best_value, self.best_table, self.best_episodes = -np.inf, None, -1
        self.last_value, self.last_table, self.last_episodes = None, None, -1
        self.decision = CONTINUE     # sticky once it says stop

    @property
    def threshold(self) -> float | None:
        """The value that counts as converged, if the optimum is known."""
        if self.optimum is None:
            return None
        return (1.0 - self.config.stop_tolerance) * self.optimum

    def due(self, train_episodes_done: int) -> bool:
        """Whether an evaluation is due: a multiple of ``evaluate_every`` was reached since
        the last observation (several at once with many envs count as one)."""
        every = self.config.evaluate_every
        return int(train_episodes_done) // every > max(self.last_episodes, 0) // every

    def observe(self, train_episodes_done: int, exact_value: float,
                table: np.ndarray | None = None) -> Decision:
        """One evaluation; returns whether to stop and why. Once it said stop it keeps
        saying so (and keeps the best policy as it was)."""
        episodes, value = int(train_episodes_done), float(exact_value)
        if episodes < self.last_episodes:
            raise ValueError(f'training episodes went back from {self.last_episodes} to '
                             f'{episodes}')
        if self.decision.stop:
            return self.decision
        c = self.config
        self.evaluations += 1
        copy = None if table is None else np.array(table, dtype=np.float64)
        self.last_value, self.last_table, self.last_episodes = value, copy, episodes
        if value > self.best_value:
            self.best_value, self.best_table, self.best_episodes = value, copy, episodes
        if value > self.progress_value + c.plateau_delta:
            self.progress_value, self.since_progress = value, 0
        else:
            self.since_progress += 1
        threshold = self.threshold
        self.streak = self.streak + 1 if threshold is not None and value >= threshold else 0
        if c.stop_rule == 'converged' and episodes >= c.min_train_episodes:
            if self.streak >= c.stop_patience:
                self.decision = Decision(True, 'converged')
            elif c.plateau_patience and self.since_progress >= c.plateau_patience:
                self.decision = Decision(True, 'plateau')
        if not self.decision.stop and self.budget and episodes >= self.budget:
            self.decision = Decision(True, 'budget')
        return self.decision

    # --- checkpoints ---------------------------------------------------------------------

    def state_dict(self) -> dict:
        state = dict(evaluations=self.evaluations, streak=self.streak,
                     since_progress=self.since_progress,
                     progress_value=float(self.progress_value),
                     best_value=float(self.best_value), best_episodes=self.best_episodes,
                     last_value=self.last_value, last_episodes=self.last_episodes,
                     stop=self.decision.stop, reason=self.decision.reason,
                     optimum=self.optimum, budget=self.budget,
                     config=self.config.as_dict())
        for name in ('best_table', 'last_table'):
            if getattr(self, name) is not None:
                state[name] = getattr(self, name).copy()
        return state

    def load_state_dict(self, state: dict) -> None:
        try:
            self.evaluations = int(state['evaluations'])
            self.streak, self.since_progress = int(state['streak']), int(state['since_progress'])
            self.progress_value = float(state['progress_value'])
            self.best_value, self.best_episodes = (float(state['best_value']),
                                                   int(state['best_episodes']))
            last = state['last_value']
            self.last_value = None if last is None else float(last)
            self.last_episodes = int(state['last_episodes'])
            self.decision = Decision(bool(state['stop']), str(state['reason']))
        except KeyError as exc:
            raise ValueError(f'convergence state without {exc}') from None
        for name in ('best_table', 'last_table'):
            table = state.get(name)
            setattr(self, name, None if table is None else np.array(table, dtype=np.float64))


def stop_point(config: ConvergenceConfig, optimum: float | None, checkpoints,
               tables=None, budget: int = 0) -> tuple[ConvergenceRule, int | None]:
    """Replays a run's ``checkpoints`` [(training episodes, exact value)] (taken every
    ``evaluate_every`` episodes) through a fresh rule; returns it as it stood when it said
    stop (or after the last checkpoint) and the index of that checkpoint (None: never).
    Exact for what an agent running the rule would have done, since the rule changes
    nothing before it says stop."""
    rule = ConvergenceRule(config, optimum, budget)
    tables = tables if tables is not None else [None] * len(checkpoints)
    for i, ((episodes, value), table) in enumerate(zip(checkpoints, tables)):
        if rule.observe(episodes, value, table).stop:
            return rule, i
    return rule, None


def make_rule(config: ConvergenceConfig, model, horizon: int, budget: int = 0):
    """(rule, evaluate) for an :class:`~rl_agent_node.agent_server.AgentCore` training on
    ``model`` with a ``horizon``-step limit, or (None, None) with stop_rule ``none``. The
    optimum is ``config.stop_optimum``, else the best stationary policy's exact value (None
    when the exact search is out of reach: then only a plateau or the budget stop it)."""
    if config.stop_rule == 'none':
        return None, None
    optimum = config.stop_optimum or None
    if optimum is None:
        try:
            optimum = best_stationary(model, horizon)[0]
        except RuntimeError:
            optimum = None
    return ConvergenceRule(config, optimum, budget), partial(greedy_value, model,
                                                             horizon=horizon)
