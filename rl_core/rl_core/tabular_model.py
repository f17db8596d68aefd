"""A finite MDP given exactly, as environments describe it and planners consume it."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TabularModel:
    """An exact finite MDP. ``transition[s, a, s']`` sums Gymnasium's ``P[s][a]`` entries that
    share a next state; ``reward[s, a, s']`` is the reward of that move; ``terminal[s]`` marks
    absorbing states (holes, goals)."""
    transition: np.ndarray
    reward: np.ndarray
    terminal: np.ndarray
    start: int
    # The start distribution over states, where episodes may start in several (Taxi: 300);
    # None: every episode starts in ``start``.
    initial: np.ndarray | None = None

    @property
    def start_distribution(self) -> np.ndarray:
        """P(s_0 = s) for every state: what an expected return "from the start" weighs."""
        if self.initial is not None:
            return self.initial
        out = np.zeros(self.n_states)
        out[self.start] = 1.0
        return out

    @property
    def n_states(self) -> int:
        return self.transition.shape[0]

    @property
    def n_actions(self) -> int:
        return self.transition.shape[1]
