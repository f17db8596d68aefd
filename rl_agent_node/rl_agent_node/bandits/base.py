"""What every bandit strategy shares: sample-average estimates, counts, and how it picks.

A strategy holds R independent runs side by side (``q`` and ``counts`` have one row per run):
the agent node runs one (R = 1, a 1 x K "Q-table" of the bandit's single state), the
experiments run thousands with the very same code. Run r draws only from its own generator
``rngs[r]``, a fixed number of uniforms per pull (``UNIFORMS_PER_PULL``), so a run picks the
same arms alone or in a batch of any size (see ``rl_core.random_streams``).

Rules common to all: arms never pulled are pulled first; ties are broken uniformly at random
with the run's generator.
"""
from __future__ import annotations

import numpy as np

from rl_core.random_streams import BlockDraws


def pick(candidates: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Per row, the floor(u * n)-th of its n True entries: uniform among the candidates."""
    n = candidates.sum(axis=1)
    k = np.minimum((u * n).astype(np.int64), n - 1)
    return np.argmax(np.cumsum(candidates, axis=1) > k[:, None], axis=1)


def argmax_untried_first(scores: np.ndarray, untried: np.ndarray | None,
                         u: np.ndarray) -> np.ndarray:
    """Per row: a random untried arm if there is one, else a random arm of maximal score."""
    best = scores == scores.max(axis=1, keepdims=True)
    if untried is None:
        return pick(best, u)
    return pick(np.where(untried.any(axis=1, keepdims=True), untried, best), u)


class RewardRangeError(ValueError):
    """The strategy's model cannot take the rewards the env pays."""


def in_unit_range(reward_range) -> bool:
    """True when an env's ``reward_range`` [low, high] (None: unbounded) lies in [0, 1]."""
    low, high = reward_range
    return low is not None and high is not None and 0.0 <= low and high <= 1.0


def range_text(reward_range) -> str:
    """``[0.0, 1.0]``, or ``(-inf, inf)`` for unbounded ends (None)."""
    low, high = reward_range
    return (f'{"(-inf" if low is None else f"[{low}"}, '
            f'{"inf)" if high is None else f"{high}]"}')


def as_generators(rng) -> list[np.random.Generator]:
    return [rng] if isinstance(rng, np.random.Generator) else list(rng)


class BanditStrategy:
    """Base of the strategies. Subclasses define :meth:`scores` (what is maximised when
    exploiting) and may override :meth:`select`.

    Driven on arrays of one entry per run: ``select(explore)`` and ``learn(actions,
    rewards)``; ``q``, ``counts`` and ``epsilon`` are what observers read. The agent node
    drives it through ``rl_agent_node.algorithms.BanditRuns`` (the algorithm interface).
    """

    name = 'bandit'
    UNIFORMS_PER_PULL = 1   # fixed, so that batches can draw ahead (tie-breaking)

    def __init__(self, config, n_arms: int, rng, initial_value: float = 0.0,
                 prior_weight: float = 0.0, step_size: float = 0.0, block: int = 1):
        self.config = config
        self.rngs = as_generators(rng)
        if not self.rngs:
            raise ValueError('at least one run (one generator) is needed')
        self.runs, self.n_arms = len(self.rngs), int(n_arms)
        # Q(a) <- Q(a) + step [R - Q(a)], step = 1 / (prior_weight + N(a)) (the sample average
        # of Algorithm 1 when prior_weight is 0, with initial_value counted prior_weight
        # times otherwise), or the constant step_size when it is > 0.
        self.q = np.full((self.runs, self.n_arms), float(initial_value))
        self.counts = np.zeros((self.runs, self.n_arms), dtype=np.int64)
        self.prior_weight = float(prior_weight)
        self.step_size = float(step_size)
        self._uniforms = BlockDraws(self.rngs, (self.UNIFORMS_PER_PULL,), 'random', block)
        self._rows = np.arange(self.runs)

    @classmethod
    def for_rewards(cls, config, reward_range):
        """The config to run with on an env paying in ``reward_range`` ([low, high], None:
        unbounded); raises :class:`RewardRangeError` when the strategy cannot serve it. Every
        strategy here but Thompson sampling takes any rewards as they are."""
        return config

    @property
    def t(self) -> np.ndarray:
        """Pulls learned from so far, per run."""
        return self.counts.sum(axis=1)

    def scores(self) -> np.ndarray:
        """(R, K) values to maximise once every arm has been tried."""
        return self.q

    def select(self, explore: bool = True) -> np.ndarray:
        u = self._uniforms.next()
        if not explore:
            return argmax_untried_first(self.q, None, u[:, 0])
        return argmax_untried_first(self.scores(), self.counts == 0, u[:, 0])

    def learn(self, actions: np.ndarray, rewards: np.ndarray) -> None:
        rows = self._rows
        self.counts[rows, actions] += 1
        if self.step_size > 0.0:
            step = self.step_size
        else:
            step = 1.0 / (self.prior_weight + self.counts[rows, actions])
        self.q[rows, actions] += step * (rewards - self.q[rows, actions])

    @property
    def epsilon(self):
        return None

    # --- what the agent's checkpoint keeps beside q and counts (BanditRuns.state_dict)

    def _extra_state(self) -> dict[str, np.ndarray]:
        return {}

    def _load_extra(self, data) -> None:
        pass
