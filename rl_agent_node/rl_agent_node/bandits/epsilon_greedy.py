"""The survey's Algorithm 1 and its relatives: greedy, epsilon-greedy (constant or decaying
epsilon), optimistic initial values, and a constant step size for drifting arms.

With probability epsilon_t a uniformly random arm (possibly the best one), otherwise an arm of
largest estimate Q(a), kept by the incremental sample average
Q(a) <- Q(a) + [R - Q(a)] / N(a). epsilon = 0 is the greedy algorithm.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rl_agent_node.bandits.base import BanditStrategy, argmax_untried_first
from rl_core.config import ValidatedConfig, param

SCHEDULES = ('constant', 'decay')


@dataclass(frozen=True)
class GreedyConfig(ValidatedConfig):
    """The greedy algorithm has nothing to tune."""


@dataclass(frozen=True)
class EpsilonGreedyConfig(ValidatedConfig):
    epsilon: float = param(0.1, 'Exploration rate epsilon (with decay: its largest value).',
                           low=0.0, high=1.0)
    epsilon_schedule: str = param(
        'constant', 'constant: epsilon_t = epsilon; decay: epsilon_t = min(epsilon, '
                    'epsilon_decay_c * K / t) at pull t (Auer et al. 2002\'s epsilon_n-greedy).',
        choices=SCHEDULES)
    epsilon_decay_c: float = param(1.0, 'The constant c of the decaying schedule.',
                                   low=0.0, high=1e9, low_open=True)


@dataclass(frozen=True)
class OptimisticConfig(ValidatedConfig):
    initial_value: float = param(
        1.0, 'Initial estimate Q_0 of every arm, counted as prior_weight pulls; above every '
             'arm\'s value it is optimistic: each arm looks good until it has been tried.',
        low=-1e6, high=1e6)
    prior_weight: float = param(
        5.0, 'How many pulls the initial estimate counts for: Q(a) = (w Q_0 + sum of its '
             'rewards) / (w + N(a)); 0 forgets it at the first pull.', low=0.0, high=1e9)


@dataclass(frozen=True)
class ConstantStepConfig(ValidatedConfig):
    epsilon: float = param(0.1, 'Exploration rate epsilon.', low=0.0, high=1.0)
    step_size: float = param(
        0.1, 'Constant step size alpha of Q(a) <- Q(a) + alpha [R - Q(a)]: an exponentially '
             'weighted average that keeps tracking drifting arms.',
        low=0.0, high=1.0, low_open=True)


class EpsilonGreedy(BanditStrategy):
    name = 'epsilon_greedy'
    # [explore?, which random arm, tie-break], drawn on every pull whatever is used.
    UNIFORMS_PER_PULL = 3

    def __init__(self, config, n_arms: int, rng, block: int = 1):
        s = self.settings(config)
        super().__init__(config, n_arms, rng, initial_value=s.get('initial_value', 0.0),
                         prior_weight=s.get('prior_weight', 0.0),
                         step_size=s.get('step_size', 0.0), block=block)
        self.epsilon_max = float(s.get('epsilon', 0.0))
        self.schedule = s.get('epsilon_schedule', 'constant')
        self.decay_c = float(s.get('epsilon_decay_c', 1.0))

    @staticmethod
    def settings(config) -> dict:
        return config.as_dict()

    def epsilon_at(self, t: np.ndarray) -> np.ndarray:
        """epsilon_t for the pull number ``t`` (1-based), per run."""
        if self.schedule == 'constant':
            return np.full(t.shape, self.epsilon_max)
        return np.minimum(self.epsilon_max, self.decay_c * self.n_arms / t)

    @property
    def epsilon(self) -> float:
        """epsilon of the next pull (of the first run)."""
        return float(self.epsilon_at(self.t[:1] + 1)[0])

    @epsilon.setter
    def epsilon(self, value: float) -> None:
        self.epsilon_max = float(value)

    def select(self, explore: bool = True) -> np.ndarray:
        u = self._uniforms.next()
        if not explore:
            return argmax_untried_first(self.q, None, u[:, 2])
        untried = self.counts == 0
        greedy = argmax_untried_first(self.q, untried, u[:, 2])
        explore_now = (u[:, 0] < self.epsilon_at(self.t + 1)) & ~untried.any(axis=1)
        random_arm = np.minimum((u[:, 1] * self.n_arms).astype(np.int64), self.n_arms - 1)
        return np.where(explore_now, random_arm, greedy)


class Greedy(EpsilonGreedy):
    name = 'greedy'

    @staticmethod
    def settings(config) -> dict:
        return {'epsilon': 0.0}


class OptimisticGreedy(EpsilonGreedy):
    name = 'optimistic_greedy'

    @staticmethod
    def settings(config) -> dict:
        return dict(config.as_dict(), epsilon=0.0)


class ConstantStep(EpsilonGreedy):
    name = 'constant_step'
