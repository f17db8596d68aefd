"""The survey's bandit claims, measured: 60 seeded runs of T = 10,000 pulls on a fixed 10-arm
Bernoulli instance, in-process (the node's classes; tests/test_bandit_nodes.py shows a run is
the same through the nodes)."""
from __future__ import annotations

import numpy as np
import pytest

from rl_agent_node.bandits.bounds import lai_robbins, ucb1_bound
from rl_experiments.bandit_runs import run_in_process
from rl_env_node.envs.bandit import BanditConfig

THETA = (0.30, 0.55, 0.20, 0.80, 0.45, 0.60, 0.10, 0.70, 0.35, 0.50)
T = 10_000
SEEDS = range(100, 160)
CONFIG = BanditConfig(arms=len(THETA), probs=THETA, horizon=T)
_cache = {}


def run(algorithm, **parameters):
    key = (algorithm, tuple(sorted(parameters.items())))
    if key not in _cache:
        _cache[key] = run_in_process(CONFIG, algorithm, parameters, SEEDS)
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
    a = run_in_process(BanditConfig(arms=10, probs=THETA, horizon=300), algorithm, {}, [1, 2])
    b = run_in_process(BanditConfig(arms=10, probs=THETA, horizon=300), algorithm, {}, [2])
    assert a.final_regret[1] == b.final_regret[0]
    assert np.array_equal(a.counts[1], b.counts[0])
