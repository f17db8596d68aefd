"""Thompson sampling with Beta-Bernoulli posteriors (beyond the survey).

Each arm's value has a Beta(alpha_0 + S(a), beta_0 + F(a)) posterior after S(a) successes and
F(a) failures; every pull draws one sample per arm from the posteriors and pulls the arm of the
largest sample, so an arm is pulled with the probability that it is the best one. A reward r
in [0, 1] that is not 0 or 1 counts r as a success and 1 - r as a failure.

The Beta samples are X / (X + Y) with X ~ Gamma(alpha), Y ~ Gamma(beta), each Gamma drawn by
Marsaglia and Tsang's (2000) rejection method from Box-Muller normals, all from the run's own
uniform stream: exact, vectorised over thousands of runs, and each run reads its stream in the
same order alone as in a batch (NumPy's ``Generator.beta`` costs a call per run per pull).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rl_agent_node.bandits.base import BanditStrategy, pick
from rl_core.config import ValidatedConfig, param
from rl_core.random_streams import UniformTape


@dataclass(frozen=True)
class ThompsonConfig(ValidatedConfig):
    prior_alpha: float = param(1.0, 'alpha_0 of every arm\'s Beta prior (1, 1: uniform).',
                               low=0.0, high=1e6, low_open=True)
    prior_beta: float = param(1.0, 'beta_0 of every arm\'s Beta prior.',
                              low=0.0, high=1e6, low_open=True)


def standard_gamma(shape: np.ndarray, tape: UniformTape) -> np.ndarray:
    """Gamma(shape, 1) samples, one per entry of the (R, M) ``shape``; row r reads run r.

    Marsaglia-Tsang for shape >= 1: d = a - 1/3, c = 1 / sqrt(9 d); draw a normal x and a
    uniform u, v = (1 + c x)^3, accept d v when v > 0 and log u < x^2/2 + d - d v + d log v.
    Shapes below 1 use Gamma(a) = Gamma(a + 1) U^(1/a). Each attempt reads three uniforms
    (two for the normal); a row's pending entries attempt in column order, round after round.
    """
    shape = np.asarray(shape, dtype=np.float64)
    runs, m = shape.shape
    boost = shape < 1.0
    d = np.where(boost, shape + 1.0, shape) - 1.0 / 3.0
    c = 1.0 / np.sqrt(9.0 * d)
    out = np.empty_like(shape)
    pending = np.ones_like(shape, dtype=bool)
    while pending.any():
        tape.reserve(3 * m)
        rank = np.cumsum(pending, axis=1) - 1
        rows, cols = np.nonzero(pending)
        base = 3 * rank[rows, cols]
        u1, u2, u3 = (tape.peek(rows, base + i) for i in range(3))
        tape.advance(3 * pending.sum(axis=1))
        x = np.sqrt(-2.0 * np.log1p(-u1)) * np.cos(2.0 * np.pi * u2)
        dd, cc = d[rows, cols], c[rows, cols]
        v = (1.0 + cc * x) ** 3
        with np.errstate(divide='ignore', invalid='ignore'):
            accept = (v > 0.0) & (np.log(u3) < 0.5 * x * x + dd - dd * v + dd * np.log(v))
        rows, cols = rows[accept], cols[accept]
        out[rows, cols] = dd[accept] * v[accept]
        pending[rows, cols] = False
    if boost.any():
        tape.reserve(m)
        rank = np.cumsum(boost, axis=1) - 1
        rows, cols = np.nonzero(boost)
        u = tape.peek(rows, rank[rows, cols])
        tape.advance(boost.sum(axis=1))
        # 1 - u lies in (0, 1]: a zero would make the sample exactly 0.
        out[rows, cols] *= (1.0 - u) ** (1.0 / shape[rows, cols])
    return out


def beta_samples(alpha: np.ndarray, beta: np.ndarray, tape: UniformTape) -> np.ndarray:
    """Beta(alpha, beta) samples for (R, K) parameters: X / (X + Y)."""
    g = standard_gamma(np.concatenate([alpha, beta], axis=1), tape)
    k = alpha.shape[1]
    return g[:, :k] / (g[:, :k] + g[:, k:])


class ThompsonSampling(BanditStrategy):
    name = 'thompson'
    UNIT_REWARDS = True

    def __init__(self, config: ThompsonConfig, n_arms: int, rng, block: int = 1):
        super().__init__(config, n_arms, rng, block=block)
        self.alpha0, self.beta0 = config.prior_alpha, config.prior_beta
        self.successes = np.zeros((self.runs, self.n_arms))
        self.failures = np.zeros((self.runs, self.n_arms))
        self.q = self.posterior_mean()
        self._tape = UniformTape(self.rngs, capacity=max(4096, 16 * self.n_arms))

    def posterior_mean(self) -> np.ndarray:
        return (self.alpha0 + self.successes) / (
            self.alpha0 + self.beta0 + self.successes + self.failures)

    def sample(self) -> np.ndarray:
        """One posterior sample per run and arm."""
        return beta_samples(self.alpha0 + self.successes, self.beta0 + self.failures,
                            self._tape)

    def select(self, explore: bool = True) -> np.ndarray:
        if not explore:
            # Greedy on the posterior means, ties broken with one uniform of the run's stream
            # (the only stream a run reads, so that batches stay run-for-run exact).
            self._tape.reserve(1)
            u = self._tape.peek(self._rows, np.zeros(self.runs, dtype=np.int64))
            self._tape.advance(np.ones(self.runs, dtype=np.int64))
            return pick(self.q == self.q.max(axis=1, keepdims=True), u)
        samples = self.sample()
        # Untried arms share the prior, so the largest of their samples is a uniformly random
        # one of them: no uniform is spent on ties (ties of continuous samples have
        # probability zero and go to the lowest index).
        untried = self.counts == 0
        masked = np.where(untried.any(axis=1, keepdims=True) & ~untried, -np.inf, samples)
        return np.argmax(masked, axis=1)

    def learn(self, actions: np.ndarray, rewards: np.ndarray) -> None:
        rewards = np.asarray(rewards, dtype=np.float64)
        bad = (rewards < 0.0) | (rewards > 1.0)
        if np.any(bad):
            raise ValueError(f'Beta-Bernoulli Thompson sampling needs rewards in [0, 1], got '
                             f'{rewards[bad][:3].tolist()}')
        rows = self._rows
        self.counts[rows, actions] += 1
        self.successes[rows, actions] += rewards
        self.failures[rows, actions] += 1.0 - rewards
        self.q = self.posterior_mean()

    def _extra_state(self) -> dict:
        return {'successes': self.successes, 'failures': self.failures}

    def _load_extra(self, data) -> None:
        self.successes = data['successes'].astype(np.float64)
        self.failures = data['failures'].astype(np.float64)
        self.q = self.posterior_mean()
