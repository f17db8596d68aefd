"""Thompson sampling (beyond the survey): pull the arm whose posterior sample is largest, so an
arm is pulled with the probability that it is the best one.

One strategy, ``thompson``, with three posterior models of an arm's value (``prior``):

- ``beta``: Beta-Bernoulli. Beta(alpha_0 + S(a), beta_0 + F(a)) after S(a) successes and F(a)
  failures; a reward r in [0, 1] that is not 0 or 1 counts r as a success and 1 - r as a
  failure. Needs rewards in [0, 1].
- ``normal``: Gaussian rewards of known standard deviation sigma (``reward_std``), a Normal
  prior N(mu_0, sigma^2 / kappa_0) on the mean; after n pulls of sum S the posterior is
  N((kappa_0 mu_0 + S) / (kappa_0 + n), sigma^2 / (kappa_0 + n)).
- ``normal_gamma``: Gaussian rewards of unknown variance, the conjugate Normal-Inverse-Gamma
  prior: sigma^2 ~ InvGamma(nu_0 / 2, nu_0 sigma_0^2 / 2) (a guess sigma_0 = ``reward_std``
  worth nu_0 = ``reward_std_count`` pulls) and mean | sigma^2 ~ N(mu_0, sigma^2 / kappa_0).
  After n pulls of mean m and sum of squared deviations M2: kappa_n = kappa_0 + n,
  mu_n = (kappa_0 mu_0 + n m) / kappa_n, alpha_n = nu_0 / 2 + n / 2,
  beta_n = nu_0 sigma_0^2 / 2 + M2 / 2 + kappa_0 n (m - mu_0)^2 / (2 kappa_n); a sample draws
  sigma^2 = beta_n / Gamma(alpha_n), then the mean from N(mu_n, sigma^2 / kappa_n).
- ``auto`` (the default) is ``beta`` when the env pays in [0, 1] and ``normal_gamma`` when its
  rewards are unbounded: :meth:`ThompsonSampling.for_rewards` resolves it from the env
  description's ``reward_range`` (built without one, ``auto`` is ``beta``).

Randomness: every draw comes from the run's own uniform stream (a :class:`UniformTape`), which
the batch reads at each run's own rate, so a run draws the same numbers alone as in a batch.
Normals are Box-Muller pairs (two uniforms each); Gamma variates are Marsaglia and Tsang's
(2000) exact rejection method, a variable number of uniforms per pull (NumPy's ``beta`` and
``gamma`` would cost a call per run per pull).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rl_agent_node.bandits.base import BanditStrategy, RewardRangeError, in_unit_range, pick
from rl_core.config import ValidatedConfig, param
from rl_core.random_streams import UniformTape

PRIORS = ('auto', 'beta', 'normal', 'normal_gamma')


@dataclass(frozen=True)
class ThompsonConfig(ValidatedConfig):
    prior: str = param(
        'auto', 'Posterior model: beta (Beta-Bernoulli, rewards in [0, 1]), normal (Gaussian '
                'rewards of known std reward_std), normal_gamma (Gaussian rewards of unknown '
                'variance), auto (beta if the env pays in [0, 1], else normal_gamma).',
        choices=PRIORS)
    prior_alpha: float = param(1.0, 'beta: alpha_0 of every arm\'s Beta prior (1, 1: uniform).',
                               low=0.0, high=1e6, low_open=True)
    prior_beta: float = param(1.0, 'beta: beta_0 of every arm\'s Beta prior.',
                              low=0.0, high=1e6, low_open=True)
    prior_mean: float = param(0.0, 'normal, normal_gamma: prior mean mu_0 of every arm.',
                              low=-1e9, high=1e9)
    prior_count: float = param(
        0.01, 'normal, normal_gamma: how many pulls the prior mean counts for (kappa_0).',
        low=0.0, high=1e9, low_open=True)
    reward_std: float = param(
        1.0, 'normal: the rewards\' known standard deviation sigma; normal_gamma: a prior '
             'guess of it, worth reward_std_count pulls.', low=0.0, high=1e9, low_open=True)
    reward_std_count: float = param(
        1.0, 'normal_gamma: how many pulls the guess reward_std counts for (nu_0).',
        low=0.0, high=1e9, low_open=True)


def box_muller(u1: np.ndarray, u2: np.ndarray) -> np.ndarray:
    """A standard normal from two uniforms in [0, 1) (1 - u1 is in (0, 1]: log is finite)."""
    return np.sqrt(-2.0 * np.log1p(-u1)) * np.cos(2.0 * np.pi * u2)


def standard_normal(runs: int, m: int, tape: UniformTape) -> np.ndarray:
    """(runs, m) standard normals, 2 m uniforms of every run's stream."""
    tape.reserve(2 * m)
    rows = np.repeat(np.arange(runs), m)
    cols = np.tile(2 * np.arange(m), runs)
    out = box_muller(tape.peek(rows, cols), tape.peek(rows, cols + 1)).reshape(runs, m)
    tape.advance(np.full(runs, 2 * m, dtype=np.int64))
    return out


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
        x = box_muller(u1, u2)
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


# --- the posterior models: sufficient statistics per run and arm, their mean and a sample ---

class BetaPosterior:
    name = 'beta'

    def __init__(self, config: ThompsonConfig, runs: int, arms: int):
        self.alpha0, self.beta0 = config.prior_alpha, config.prior_beta
        self.successes = np.zeros((runs, arms))
        self.failures = np.zeros((runs, arms))

    def learn(self, rows, actions, rewards, counts) -> None:
        bad = (rewards < 0.0) | (rewards > 1.0)
        if np.any(bad):
            raise ValueError(f'Beta-Bernoulli Thompson sampling needs rewards in [0, 1], got '
                             f'{rewards[bad][:3].tolist()}')
        self.successes[rows, actions] += rewards
        self.failures[rows, actions] += 1.0 - rewards

    def mean(self, counts) -> np.ndarray:
        return (self.alpha0 + self.successes) / (self.alpha0 + self.beta0 + counts)

    def sample(self, counts, tape: UniformTape) -> np.ndarray:
        return beta_samples(self.alpha0 + self.successes, self.beta0 + self.failures, tape)

    def state(self) -> dict:
        return {'successes': self.successes, 'failures': self.failures}


class NormalPosterior:
    """Known sigma; also the base of the unknown-variance model (which keeps more)."""
    name = 'normal'

    def __init__(self, config: ThompsonConfig, runs: int, arms: int):
        self.mu0, self.kappa0 = config.prior_mean, config.prior_count
        self.sigma = config.reward_std
        self.average = np.zeros((runs, arms))   # sample mean of each arm's rewards

    def learn(self, rows, actions, rewards, counts) -> None:
        n = counts[rows, actions]
        self.average[rows, actions] += (rewards - self.average[rows, actions]) / n

    def mean(self, counts) -> np.ndarray:
        return (self.kappa0 * self.mu0 + counts * self.average) / (self.kappa0 + counts)

    def sample(self, counts, tape: UniformTape) -> np.ndarray:
        z = standard_normal(*counts.shape, tape)
        return self.mean(counts) + self.sigma / np.sqrt(self.kappa0 + counts) * z

    def state(self) -> dict:
        return {'average': self.average}


class NormalGammaPosterior(NormalPosterior):
    name = 'normal_gamma'

    def __init__(self, config: ThompsonConfig, runs: int, arms: int):
        super().__init__(config, runs, arms)
        self.alpha0 = config.reward_std_count / 2.0
        self.beta0 = config.reward_std_count * config.reward_std ** 2 / 2.0
        self.squares = np.zeros((runs, arms))   # M2: sum of squared deviations from the mean

    def learn(self, rows, actions, rewards, counts) -> None:
        # Welford's update: M2 += (r - old mean)(r - new mean), stable for any offset.
        before = rewards - self.average[rows, actions]
        super().learn(rows, actions, rewards, counts)
        self.squares[rows, actions] += before * (rewards - self.average[rows, actions])

    def sample(self, counts, tape: UniformTape) -> np.ndarray:
        kappa = self.kappa0 + counts
        beta = (self.beta0 + 0.5 * self.squares
                + 0.5 * self.kappa0 * counts * (self.average - self.mu0) ** 2 / kappa)
        variance = beta / standard_gamma(self.alpha0 + 0.5 * counts, tape)
        z = standard_normal(*counts.shape, tape)
        return self.mean(counts) + np.sqrt(variance / kappa) * z

    def state(self) -> dict:
        return {'average': self.average, 'squares': self.squares}


POSTERIORS = {cls.name: cls for cls in (BetaPosterior, NormalPosterior, NormalGammaPosterior)}


class ThompsonSampling(BanditStrategy):
    name = 'thompson'

    def __init__(self, config: ThompsonConfig, n_arms: int, rng, block: int = 1):
        super().__init__(config, n_arms, rng, block=block)
        prior = 'beta' if config.prior == 'auto' else config.prior
        self.posterior = POSTERIORS[prior](config, self.runs, self.n_arms)
        self.q = self.posterior.mean(self.counts)
        self._tape = UniformTape(self.rngs, capacity=max(4096, 16 * self.n_arms))

    @classmethod
    def for_rewards(cls, config: ThompsonConfig, reward_range) -> ThompsonConfig:
        """``auto`` made beta or normal_gamma by the env's reward range; beta refused for
        rewards outside [0, 1]."""
        unit = in_unit_range(reward_range)
        if config.prior == 'auto':
            return config.replace(prior='beta' if unit else 'normal_gamma')
        if config.prior == 'beta' and not unit:
            raise RewardRangeError('thompson with prior beta needs rewards in [0, 1] (prior '
                                   'normal, normal_gamma or auto takes any rewards)')
        return config

    def sample(self) -> np.ndarray:
        """One posterior sample per run and arm."""
        return self.posterior.sample(self.counts, self._tape)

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
        rows = self._rows
        counts = self.counts.copy()
        counts[rows, actions] += 1
        self.posterior.learn(rows, actions, rewards, counts)   # may refuse the rewards
        self.counts = counts
        self.q = self.posterior.mean(self.counts)

    def _extra_state(self) -> dict:
        return dict(self.posterior.state(), posterior=np.array(self.posterior.name))

    def _load_extra(self, data) -> None:
        # States saved before the Gaussian models carry no name: they are Beta posteriors.
        saved = str(data['posterior']) if 'posterior' in data else 'beta'
        if saved != self.posterior.name:
            raise ValueError(f'a {saved} posterior, this run keeps a {self.posterior.name} one')
        for key in self.posterior.state():
            setattr(self.posterior, key, data[key].astype(np.float64))
        self.q = self.posterior.mean(self.counts)
