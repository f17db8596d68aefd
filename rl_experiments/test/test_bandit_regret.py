"""The survey's bandit claims, measured: 60 seeded runs of T = 10,000 pulls on a fixed 10-arm
Bernoulli instance, in-process (the node's classes; tests/test_bandit_nodes.py shows a run is
the same through the nodes); Thompson sampling on Gaussian arms; every strategy on every kind of
bandit the env offers."""
from __future__ import annotations

import numpy as np
import pytest

from rl_agent_node.bandits import RewardRangeError
from rl_agent_node.bandits.bounds import lai_robbins, ucb1_bound
from rl_experiments.bandit_runs import PRESETS, run_bandits
from rl_env_node.envs.bandit import BanditConfig

THETA = (0.30, 0.55, 0.20, 0.80, 0.45, 0.60, 0.10, 0.70, 0.35, 0.50)
T = 10_000
SEEDS = range(100, 160)
CONFIG = BanditConfig(arms=len(THETA), probs=THETA, horizon=T)
_cache = {}


def run(algorithm, **parameters):
    key = (algorithm, tuple(sorted(parameters.items())))
    if key not in _cache:
        _cache[key] = run_bandits(CONFIG, algorithm, parameters, SEEDS)
    return _cache[key]


def slope(result, start: int, stop: int) -> float:
    """Mean regret added per pull between pulls ``start`` and ``stop``."""
    mean = result.mean_regret()
    return (mean[stop - 1] - mean[start - 1]) / (stop - start)


def late_slope(result) -> float:
    return slope(result, T // 2, T)


def test_ucb1_stays_below_the_auer_bound():
    r = run('ucb1')
    assert r.final_regret.mean() + 3 * r.standard_error()[-1] < ucb1_bound(THETA, T)
    # ... at every horizon along the way, not only at T.
    t = np.arange(len(THETA) + 1, T + 1)
    assert np.all(r.mean_regret()[t - 1] < ucb1_bound(THETA, t))


def test_thompson_sampling_beats_ucb1():
    thompson, ucb1 = run('thompson'), run('ucb1')
    gap = ucb1.final_regret.mean() - thompson.final_regret.mean()
    assert gap > 3 * np.hypot(ucb1.standard_error()[-1], thompson.standard_error()[-1])


def test_constant_epsilon_greedy_regret_grows_linearly():
    eps = 0.1
    r = run('epsilon_greedy', epsilon=eps)
    # A random pull costs the mean gap on average: a slope of epsilon * mean gap = 0.0345,
    # and it does not flatten: as steep over the second half as over the second quarter.
    expected = eps * np.mean(max(THETA) - np.array(THETA))
    assert late_slope(r) > 0.7 * expected
    assert late_slope(r) > 0.85 * slope(r, T // 4, T // 2)
    # Logarithmic regret flattens instead: each doubling of t adds about the same regret, so
    # the slope halves (UCB1), and Thompson's is all but flat.
    ucb1 = run('ucb1')
    assert late_slope(ucb1) < 0.7 * slope(ucb1, T // 4, T // 2)
    assert late_slope(r) > 2 * late_slope(ucb1)
    assert late_slope(run('thompson')) < 0.1 * expected


def test_greedy_gets_stuck_on_a_suboptimal_arm_in_a_measurable_share_of_runs():
    r = run('greedy')
    best = int(np.argmax(THETA))
    stuck = r.counts.argmax(axis=1) != best
    assert 0.1 <= stuck.mean() <= 0.9, stuck.mean()
    # Stuck runs pay a constant gap per pull: their regret is linear, far above the others'.
    assert r.final_regret[stuck].min() > r.final_regret[~stuck].max()


def test_the_asymptotic_lower_bound_is_a_log_curve_that_uniformly_good_strategies_approach():
    # Lai-Robbins is asymptotic: at T = 10,000 Thompson sits below it, within a factor 3.
    lr = lai_robbins(THETA, T)
    assert lr / 3 < run('thompson').final_regret.mean() < 3 * lr


@pytest.mark.parametrize('algorithm', ['ucb1', 'thompson', 'greedy'])
def test_runs_are_reproducible(algorithm):
    a = run_bandits(BanditConfig(arms=10, probs=THETA, horizon=300), algorithm, {}, [1, 2])
    b = run_bandits(BanditConfig(arms=10, probs=THETA, horizon=300), algorithm, {}, [2])
    assert a.final_regret[1] == b.final_regret[0]
    assert np.array_equal(a.counts[1], b.counts[0])


# --- Gaussian arms ---------------------------------------------------------------------------

# The first ten draws of N(0, 1) from numpy.random.default_rng(0), rounded (docs/bandits.md):
# best arm 6 (1.30), closest rival arm 7 (0.95).
GAUSSIAN_THETA = (0.13, -0.13, 0.64, 0.1, -0.54, 0.36, 1.3, 0.95, -0.7, -1.27)
GAUSSIAN = BanditConfig(arms=10, probs=GAUSSIAN_THETA, distribution='gaussian', horizon=3000)
THOMPSON_PRIORS = [{}, {'prior': 'beta'}, {'prior': 'normal'}, {'prior': 'normal_gamma'}]


def test_gaussian_thompson_sampling_learns_far_better_than_greedy():
    # Measured over 8 blocks of 100 seeds: greedy 360-582 (24-42% of its runs stuck),
    # Thompson (normal_gamma) 129-139, with known sigma 95-105; the bounds below leave room
    # for 4 standard errors of greedy's share of stuck runs.
    seeds = range(300, 400)
    greedy = run_bandits(GAUSSIAN, 'greedy', {}, seeds)
    unknown = run_bandits(GAUSSIAN, 'thompson', {}, seeds)       # auto: normal_gamma
    known = run_bandits(GAUSSIAN, 'thompson', {'prior': 'normal'}, seeds)
    best = int(np.argmax(GAUSSIAN_THETA))
    assert unknown.final_regret.mean() < 0.6 * greedy.final_regret.mean()
    assert np.mean(unknown.counts.argmax(axis=1) != best) < 0.05
    assert np.mean(greedy.counts.argmax(axis=1) != best) > 0.1
    assert unknown.optimal_pulls[-300:].mean() / unknown.runs > 0.9
    # Knowing sigma is worth something: the posterior is not a heavy-tailed Student t.
    assert known.final_regret.mean() < 0.85 * unknown.final_regret.mean()
    # ... and its regret grows like log t: the late slope well below the early one.
    assert late_slope_of(known) < 0.5 * slope_of(known, 300, 600)


def slope_of(result, start: int, stop: int) -> float:
    mean = result.mean_regret()
    return (mean[stop - 1] - mean[start - 1]) / (stop - start)


def late_slope_of(result) -> float:
    horizon = len(result.regret_sum)
    return slope_of(result, horizon // 2, horizon)


def variants():
    for label, (algorithm, parameters) in PRESETS.items():
        yield label, algorithm, parameters
    for parameters in THOMPSON_PRIORS[1:]:
        yield f'thompson:{parameters["prior"]}', 'thompson', parameters


@pytest.mark.parametrize('distribution', ['bernoulli', 'gaussian'])
@pytest.mark.parametrize('drift', [0.0, 0.01])
@pytest.mark.parametrize('label,algorithm,parameters', list(variants()))
def test_every_strategy_runs_on_every_bandit(label, algorithm, parameters, distribution,
                                             drift):
    config = BanditConfig(arms=5, distribution=distribution, drift=drift, horizon=200)
    if distribution == 'gaussian' and parameters.get('prior') == 'beta':
        with pytest.raises(RewardRangeError, match='prior beta'):
            run_bandits(config, algorithm, parameters, range(4))
        return
    r = run_bandits(config, algorithm, parameters, range(4), record=True)
    assert np.all(r.counts.sum(axis=1) == 200)
    assert np.all(np.isfinite(r.q)) and np.all(np.isfinite(r.regret))
    assert np.all(np.diff(r.regret, axis=1) >= 0), 'regret against the current best arm'
    assert np.array_equal(r.optimal_counts, (np.diff(r.regret, axis=1, prepend=0) == 0).sum(1))


@pytest.mark.parametrize('parameters', THOMPSON_PRIORS[:1] + THOMPSON_PRIORS[2:])
@pytest.mark.parametrize('drift', [0.0, 0.01])
def test_a_gaussian_thompson_run_alone_is_the_same_run_in_a_batch_of_50(parameters, drift):
    config = BanditConfig(arms=10, probs=GAUSSIAN_THETA, distribution='gaussian', drift=drift,
                          horizon=400)
    seeds = np.arange(700, 750)
    batch = run_bandits(config, 'thompson', parameters, seeds, record=True, block=64)
    for r in (0, 23, 49):
        alone = run_bandits(config, 'thompson', parameters, seeds[r:r + 1], record=True,
                            block=1)
        assert np.array_equal(alone.actions[0], batch.actions[r])
        assert np.array_equal(alone.regret[0], batch.regret[r])
        assert np.array_equal(alone.q[0], batch.q[r])
