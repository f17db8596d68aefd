import math

import numpy as np
import pytest

from rl_agent_node import checkpoints
from rl_agent_node.algorithms import ALGORITHMS, DescriptionError, build_algorithm
from rl_agent_node.bandits import STRATEGIES, RewardRangeError, make_strategy
from rl_agent_node.bandits.base import argmax_untried_first, pick
from rl_agent_node.bandits.bounds import kl_bernoulli, lai_robbins, ucb1_bound
from rl_agent_node.bandits.thompson import (ThompsonConfig, ThompsonSampling, beta_samples,
                                            standard_normal)
from rl_core.batches import Transitions
from rl_core.config import ConfigError
from rl_core.random_streams import UniformTape

DESCRIPTION = {'env_id': 'Bandit-v0', 'observation_space': {'type': 'Discrete', 'n': 1},
               'action_space': {'type': 'Discrete', 'n': 4}, 'reward_range': [0.0, 1.0]}
UNBOUNDED = (None, None)
# Every strategy, and Thompson sampling with each of its posterior models.
VARIANTS = [(name, {}) for name in sorted(STRATEGIES)] + [
    ('thompson', {'prior': prior}) for prior in ('beta', 'normal', 'normal_gamma')]


def rng(seed=0):
    return np.random.default_rng(seed)


def pull(agent, arm, reward):
    """One pull of a one-run strategy: ``learn`` on arrays of one entry."""
    agent.learn(np.array([arm]), np.array([float(reward)]))


def choose(agent, explore=True):
    """The arm a one-run strategy picks."""
    return int(agent.select(explore)[0])


def test_incremental_mean_equals_batch_mean():
    agent = make_strategy('greedy', 3, rng())
    rewards = {0: [], 1: [], 2: []}
    data = np.random.default_rng(1)
    for _ in range(500):
        a, r = int(data.integers(3)), float(data.normal())
        pull(agent, a, r)
        rewards[a].append(r)
    for a in range(3):
        assert agent.q[0, a] == pytest.approx(np.mean(rewards[a]), abs=1e-12)
        assert agent.counts[0, a] == len(rewards[a])


@pytest.mark.parametrize('name', sorted(STRATEGIES))
def test_every_strategy_pulls_every_arm_in_its_first_k_pulls(name):
    k = 7
    agent = make_strategy(name, k, rng(3))
    pulled = []
    for _ in range(k):
        a = choose(agent)
        pulled.append(a)
        pull(agent, a, 1.0)   # a pull that paid: greedy would stick to it
    assert sorted(pulled) == list(range(k))


def test_untried_arms_come_in_random_order():
    orders = {tuple(first_pulls(seed)) for seed in range(20)}
    assert len(orders) > 10


def first_pulls(seed, k=4):
    agent = make_strategy('ucb1', k, rng(seed))
    out = []
    for _ in range(k):
        a = choose(agent)
        out.append(a)
        pull(agent, a, 0.0)
    return out


def test_ties_are_broken_uniformly_at_random():
    scores = np.array([[1.0, 3.0, 3.0, 0.0, 3.0]] * 30000)
    u = np.random.default_rng(0).random(30000)
    chosen = argmax_untried_first(scores, None, u)
    assert set(chosen) == {1, 2, 4}
    assert np.allclose(np.bincount(chosen, minlength=5)[[1, 2, 4]] / 30000, 1 / 3, atol=0.01)
    assert pick(np.array([[False, True, False, True]]), np.array([0.99]))[0] == 3


def pulled_once_each(name, rewards, **params):
    agent = make_strategy(name, len(rewards), rng(), **params)
    for a, r in enumerate(rewards):
        pull(agent, a, r)
    return agent


def test_ucb1_bonus_by_hand():
    agent = pulled_once_each('ucb1', [1.0, 0.0, 1.0])
    pull(agent, 0, 0.0)               # arm 0: two pulls, mean 0.5; t = 4
    expected = [math.sqrt(2 * math.log(4) / 2), math.sqrt(2 * math.log(4)),
                math.sqrt(2 * math.log(4))]
    assert np.allclose(agent.bonus()[0], expected)
    assert np.allclose(agent.scores()[0], np.array([0.5, 0.0, 1.0]) + expected)
    assert choose(agent) == 2         # 1 + 1.665 beats 0.5 + 1.177 and 0 + 1.665


def test_hoeffding_bonus_by_hand():
    agent = pulled_once_each('ucb_hoeffding', [0.0, 1.0], p=0.05)
    for _ in range(3):
        pull(agent, 1, 1.0)           # arm 1: 4 pulls
    assert np.allclose(agent.bonus()[0], [math.sqrt(-math.log(0.05) / 2),
                                          math.sqrt(-math.log(0.05) / 8)])
    assert agent.bonus()[0, 0] == pytest.approx(1.2239, abs=1e-4)


def test_unpulled_arms_have_an_infinite_bonus():
    agent = make_strategy('ucb1', 3, rng())
    pull(agent, 1, 1.0)
    assert np.isinf(agent.bonus()[0, [0, 2]]).all() and np.isfinite(agent.bonus()[0, 1])


def test_epsilon_greedy_explores_at_rate_epsilon():
    agent = pulled_once_each('epsilon_greedy', [0.0, 1.0, 0.0, 0.0], epsilon=0.2)
    picks = np.array([choose(agent) for _ in range(20000)])
    # Greedy is arm 1; a random pull picks each arm with epsilon / K.
    assert np.mean(picks != 1) == pytest.approx(0.2 * 3 / 4, abs=0.01)
    assert agent.epsilon == 0.2


def test_decaying_epsilon_follows_its_schedule():
    agent = make_strategy('epsilon_greedy', 4, rng(), epsilon=1.0, epsilon_schedule='decay',
                          epsilon_decay_c=2.0)
    assert np.allclose(agent.epsilon_at(np.array([1, 8, 80])), [1.0, 1.0, 0.1])


def test_greedy_never_explores_and_eval_is_greedy():
    agent = pulled_once_each('greedy', [0.0, 1.0, 0.0])
    assert {choose(agent) for _ in range(200)} == {1}
    agent = pulled_once_each('epsilon_greedy', [0.0, 1.0, 0.0], epsilon=1.0)
    assert {choose(agent, explore=False) for _ in range(200)} == {1}


def test_optimistic_initial_value_counts_as_prior_pulls():
    agent = make_strategy('optimistic_greedy', 2, rng(), initial_value=1.0, prior_weight=4.0)
    for r in (0.0, 0.0, 1.0):
        pull(agent, 0, r)
    assert agent.q[0, 0] == pytest.approx((4 * 1.0 + 1.0) / 7)
    assert agent.q[0, 1] == 1.0


def test_constant_step_size_weights_recent_rewards_exponentially():
    agent = make_strategy('constant_step', 2, rng(), epsilon=0.0, step_size=0.5)
    for r in (1.0, 0.0, 0.0):
        pull(agent, 0, r)
    assert agent.q[0, 0] == pytest.approx(0.125)


def test_thompson_posterior_and_its_exact_beta_sampler():
    agent = make_strategy('thompson', 2, rng(), prior_alpha=1.0, prior_beta=1.0)
    for r in (1.0, 1.0, 0.0, 0.5):
        pull(agent, 1, r)
    posterior = agent.posterior
    assert posterior.successes[0, 1] == 2.5 and posterior.failures[0, 1] == 1.5
    assert agent.q[0, 1] == pytest.approx(3.5 / 6) and agent.q[0, 0] == 0.5
    with pytest.raises(ValueError):
        pull(agent, 0, 2.0)
    assert agent.counts[0, 0] == 0, 'a refused reward leaves the counts alone'
    tape = UniformTape([rng(4)], capacity=1 << 16)
    for a, b in ((1.0, 1.0), (0.4, 3.0), (30.0, 70.0)):
        s = np.concatenate([beta_samples(np.full((1, 500), a), np.full((1, 500), b), tape)[0]
                            for _ in range(40)])
        mean, var = a / (a + b), a * b / ((a + b) ** 2 * (a + b + 1))
        assert s.mean() == pytest.approx(mean, abs=4 * math.sqrt(var / s.size))
        assert s.var() == pytest.approx(var, rel=0.05)
        assert np.all((s >= 0) & (s <= 1))


def test_box_muller_normals_have_standard_moments():
    tape = UniformTape([rng(5)], capacity=1 << 16)
    z = np.concatenate([standard_normal(1, 1000, tape)[0] for _ in range(40)])
    assert abs(z.mean()) < 4 / math.sqrt(z.size)
    assert z.var() == pytest.approx(1.0, rel=0.03)
    assert np.mean(np.abs(z) < 1.0) == pytest.approx(0.6827, abs=0.01)


def gaussian_agent(prior, rewards, **params):
    """Arm 1 learned from ``rewards``, arm 0 untouched."""
    agent = make_strategy('thompson', 2, rng(), reward_range=UNBOUNDED, prior=prior, **params)
    for r in rewards:
        pull(agent, 1, float(r))
    return agent


def test_normal_posterior_with_known_sigma_by_hand():
    rewards = [3.0, 5.0, 4.5, 2.5]
    agent = gaussian_agent('normal', rewards, prior_mean=1.0, prior_count=2.0, reward_std=2.0)
    # N((kappa_0 mu_0 + S) / (kappa_0 + n), sigma^2 / (kappa_0 + n)) = N(17 / 6, 4 / 6)
    assert agent.q[0, 1] == pytest.approx((2 * 1.0 + 15.0) / 6) and agent.q[0, 0] == 1.0
    samples = np.stack([agent.sample()[0] for _ in range(20000)])
    assert samples[:, 1].mean() == pytest.approx(17 / 6, abs=0.03)
    assert samples[:, 1].var() == pytest.approx(4 / 6, rel=0.04)
    assert samples[:, 0].var() == pytest.approx(4 / 2, rel=0.04)   # the prior: sigma^2 / kappa_0


def test_normal_gamma_posterior_by_hand():
    data = np.random.default_rng(2).normal(40.0, 3.0, size=25)   # far from the prior mean
    agent = gaussian_agent('normal_gamma', data, prior_mean=0.0, prior_count=0.5,
                           reward_std=1.0, reward_std_count=2.0)
    posterior, n = agent.posterior, len(data)
    assert posterior.average[0, 1] == pytest.approx(data.mean())
    assert posterior.squares[0, 1] == pytest.approx(np.sum((data - data.mean()) ** 2))
    kappa, alpha = 0.5 + n, 1.0 + n / 2
    beta = 1.0 + posterior.squares[0, 1] / 2 + 0.5 * n * data.mean() ** 2 / (2 * kappa)
    mu = n * data.mean() / kappa
    assert agent.q[0, 1] == pytest.approx(mu)
    # The mean's marginal posterior is a Student t: mean mu, variance beta / ((alpha - 1) kappa).
    samples = np.stack([agent.sample()[0, 1] for _ in range(20000)])
    var = beta / ((alpha - 1) * kappa)
    assert samples.mean() == pytest.approx(mu, abs=4 * math.sqrt(var / samples.size))
    assert samples.var() == pytest.approx(var, rel=0.06)


def test_thompson_picks_its_model_by_the_rewards_and_refuses_beta_for_unbounded_ones():
    assert make_strategy('thompson', 3, rng()).posterior.name == 'beta'
    assert make_strategy('thompson', 3, rng(), reward_range=UNBOUNDED).posterior.name == \
        'normal_gamma'
    assert make_strategy('thompson', 3, rng(), prior='normal').posterior.name == 'normal'
    assert ThompsonSampling.for_rewards(ThompsonConfig(), (0.0, 1.0)).prior == 'beta'
    with pytest.raises(RewardRangeError, match='prior beta'):
        make_strategy('thompson', 3, rng(), reward_range=UNBOUNDED, prior='beta')
    with pytest.raises(RewardRangeError):
        make_strategy('thompson', 3, rng(), reward_range=(-1.0, 1.0), prior='beta')


@pytest.mark.parametrize('name,params', VARIANTS)
def test_a_run_picks_the_same_arms_alone_and_in_a_batch_of_50(name, params):
    """Run r of a batch is the run a node seeded with seed r makes: the experiments'
    premise."""
    seeds, k, steps = list(range(100, 150)), 5, 150
    gaussian = name != 'thompson' or params.get('prior') in ('normal', 'normal_gamma')
    noise = np.random.default_rng(0).standard_normal((steps, len(seeds), k))

    def reward(t, run, arm):
        return noise[t, run, arm] + arm if gaussian else float(noise[t, run, arm] < 0.0)

    batch = make_strategy(name, k, [rng(s) for s in seeds], block=16, **params)
    watched = [0, 17, 49]
    alone = {r: make_strategy(name, k, rng(seeds[r]), **params) for r in watched}
    for t in range(steps):
        a = batch.select()
        batch.learn(a, np.array([reward(t, r, a[r]) for r in range(len(seeds))]))
        for r, agent in alone.items():
            b = choose(agent)
            assert b == a[r], (t, r)
            pull(agent, b, reward(t, r, b))
    for r, agent in alone.items():
        assert np.array_equal(batch.q[r], agent.q[0])
        assert np.array_equal(batch.counts[r], agent.counts[0])


@pytest.mark.parametrize('name,params,bad', [
    ('epsilon_greedy', {'epsilon': -0.1}, 'epsilon'),
    ('epsilon_greedy', {'epsilon': 1.5}, 'epsilon'),
    ('constant_step', {'epsilon': -0.1}, 'epsilon'),
    ('constant_step', {'step_size': 0.0}, 'step_size'),
    ('ucb_hoeffding', {'p': 0.0}, 'p'), ('ucb_hoeffding', {'p': 1.0}, 'p'),
    ('ucb_hoeffding', {'p': 1.5}, 'p'), ('ucb1', {'exploration': 0.0}, 'exploration'),
    ('thompson', {'prior_alpha': 0.0}, 'prior_alpha'),
    ('thompson', {'prior': 'cauchy'}, 'prior'), ('thompson', {'reward_std': 0.0}, 'reward_std'),
    ('thompson', {'prior_count': -1.0}, 'prior_count'),
    ('epsilon_greedy', {'epsilon_schedule': 'sometimes'}, 'epsilon_schedule')])
def test_bad_parameters_name_themselves(name, params, bad):
    with pytest.raises(ConfigError) as err:
        make_strategy(name, 3, rng(), **params)
    assert err.value.name == bad


def test_agent_node_algorithms_include_the_bandits_and_check_the_env():
    for name in STRATEGIES:
        algo = build_algorithm(name, ALGORITHMS[name].config_cls(), DESCRIPTION, 0, 1)
        assert algo.table().shape == algo.counts().shape == (1, 4)
    with pytest.raises(DescriptionError):
        build_algorithm('ucb1', ALGORITHMS['ucb1'].config_cls(), dict(
            DESCRIPTION, observation_space={'type': 'Discrete', 'n': 16}), 0, 1)
    config_cls = ALGORITHMS['thompson'].config_cls
    gaussian = dict(DESCRIPTION, reward_range=[None, None])
    algo = build_algorithm('thompson', config_cls(), gaussian, 0, 1)
    assert algo.strategy.posterior.name == 'normal_gamma'
    with pytest.raises(DescriptionError, match=r'prior beta.*Bandit-v0 pays in \(-inf, inf\)'):
        build_algorithm('thompson', config_cls(prior='beta'), gaussian, 0, 1)


def bandit_algorithm(name, rewards=(), seed=0, **params):
    """The agent's algorithm ``name`` over len(rewards) arms (one run), each arm pulled once
    with its reward."""
    description = dict(DESCRIPTION, action_space={'type': 'Discrete', 'n': len(rewards)})
    if params.get('prior', 'beta') != 'beta':
        description['reward_range'] = [None, None]
    algo = build_algorithm(name, ALGORITHMS[name].config_cls(**params), description, seed, 1)
    for a, r in enumerate(rewards):
        algo.learn(Transitions.of(0, 0, a, r, 0, False))
    return algo


def saved(algo, path):
    """``algo`` through the agent's checkpoint (the one save format): its state as loaded."""
    checkpoints.save(path, checkpoints.AgentState(algo.name), algo)
    return checkpoints.load(path)[1]


@pytest.mark.parametrize('name,params', [('ucb1', {}), ('epsilon_greedy', {})] + [
    ('thompson', {'prior': prior}) for prior in ('beta', 'normal', 'normal_gamma')])
def test_a_strategy_round_trips_through_the_agent_checkpoint(name, params, tmp_path):
    agent = bandit_algorithm(name, [0.0, 1.0, 1.0], **params)
    agent.learn(Transitions.of(0, 0, 2, 0.0, 0, False))
    state = saved(agent, str(tmp_path / 'agent.npz'))
    assert sorted(p.name for p in tmp_path.iterdir()) == ['agent.npz'], 'no temp file left'
    other = bandit_algorithm(name, [0.0, 0.0, 0.0], **params)
    other.load_state_dict(state)
    assert np.array_equal(other.table(), agent.table())
    assert np.array_equal(other.counts(), agent.counts())
    if name == 'thompson':   # the same posterior: the same samples from the same stream
        fresh = bandit_algorithm(name, [0.0, 0.0, 0.0], seed=9, **params)
        fresh.load_state_dict(state)
        twin = bandit_algorithm(name, [0.0, 1.0, 1.0], seed=9, **params)
        twin.learn(Transitions.of(0, 0, 2, 0.0, 0, False))
        assert np.array_equal(fresh.strategy.sample(), twin.strategy.sample())
    wrong = bandit_algorithm('greedy', [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=f'a {name} state, not greedy'):
        wrong.load_state_dict(state)


def test_a_posterior_of_another_model_is_refused(tmp_path):
    state = saved(bandit_algorithm('thompson', [0.0, 1.0]), str(tmp_path / 'beta.npz'))
    other = bandit_algorithm('thompson', [0.0, 0.0], prior='normal')
    with pytest.raises(ValueError, match='beta posterior'):
        other.load_state_dict(state)


def test_bounds_by_hand():
    theta = [0.9, 0.8, 0.5]
    kl = kl_bernoulli(0.8, 0.9)
    assert kl == pytest.approx(0.8 * math.log(0.8 / 0.9) + 0.2 * math.log(0.2 / 0.1))
    lr = (0.1 / kl + 0.4 / kl_bernoulli(0.5, 0.9)) * math.log(1000)
    assert lai_robbins(theta, 1000) == pytest.approx(lr)
    auer = 8 * (1 / 0.1 + 1 / 0.4) * math.log(1000) + (1 + math.pi ** 2 / 3) * 0.5
    assert ucb1_bound(theta, 1000) == pytest.approx(auer)
    assert lai_robbins([0.5, 1.0], 100) == 0.0   # an arm paying always: KL is infinite


