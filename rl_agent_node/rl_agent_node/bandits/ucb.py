"""Upper confidence bounds: pull argmax_a Q(a) + U(a).

Hoeffding's inequality P[Q(a) > Q_t(a) + U] <= exp(-2 N(a) U^2) set equal to a threshold p
gives U(a) = sqrt(-log p / (2 N(a))); letting p = t^-4 shrink with the pull count t gives
UCB1, U(a) = sqrt(2 ln t / N(a)) (Auer, Cesa-Bianchi and Fischer 2002).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rl_agent_node.bandits.base import BanditStrategy
from rl_core.config import ValidatedConfig, param


@dataclass(frozen=True)
class UCBHoeffdingConfig(ValidatedConfig):
    p: float = param(0.01, 'Threshold p of the Hoeffding bound U(a) = sqrt(-log p / (2 N(a))): '
                           'the probability allowed for the true value to lie above Q(a) + U(a).',
                     low=0.0, high=1.0, low_open=True, high_open=True)


@dataclass(frozen=True)
class UCB1Config(ValidatedConfig):
    exploration: float = param(2.0, 'c in U(a) = sqrt(c ln t / N(a)); 2 is UCB1, the value '
                                     'its finite-time regret bound is proved for.',
                               low=0.0, high=1e6, low_open=True)


class UCBHoeffding(BanditStrategy):
    name = 'ucb_hoeffding'

    def __init__(self, config: UCBHoeffdingConfig, n_arms: int, rng, block: int = 1):
        super().__init__(config, n_arms, rng, block=block)
        self.log_p = math.log(config.p)

    def bonus(self) -> np.ndarray:
        """U(a) per run and arm; infinite for an arm never pulled."""
        with np.errstate(divide='ignore'):
            return np.sqrt(-self.log_p / (2.0 * self.counts))

    def scores(self) -> np.ndarray:
        return self.q + self.bonus()


class UCB1(BanditStrategy):
    name = 'ucb1'

    def __init__(self, config: UCB1Config, n_arms: int, rng, block: int = 1):
        super().__init__(config, n_arms, rng, block=block)
        self.exploration = config.exploration

    def bonus(self) -> np.ndarray:
        """U(a) = sqrt(c ln t / N(a)), t the pulls so far; infinite for an arm never pulled."""
        t = self.t[:, None].astype(np.float64)
        with np.errstate(divide='ignore', invalid='ignore'):
            u = np.sqrt(self.exploration * np.log(np.maximum(t, 1.0)) / self.counts)
        return np.where(self.counts == 0, np.inf, u)

    def scores(self) -> np.ndarray:
        return self.q + self.bonus()
