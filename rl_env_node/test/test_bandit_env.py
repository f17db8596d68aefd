import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from rl_env_node.envs import bandit
from rl_env_node.envs.bandit import BanditConfig, BanditEnv, seeded_arms
from rl_env_node.envs.registry import ENVIRONMENTS, STEP_INFO_TOPICS
from rl_core.config import ConfigError

THETA = (0.2, 0.5, 0.8)


@pytest.mark.parametrize('kw', [
    {}, {'probs': THETA, 'arms': 3}, {'distribution': 'gaussian', 'arms': 4},
    {'drift': 0.05, 'arms': 4}, {'distribution': 'gaussian', 'drift': 0.1, 'arms': 2}])
def test_passes_the_gymnasium_env_checker(kw):
    check_env(BanditEnv(BanditConfig(horizon=50, **kw)), skip_render_check=True)
    check_env(gym.make(bandit.ENV_ID, horizon=50, **kw).unwrapped, skip_render_check=True)


def test_registered_id_single_state_and_truncation_at_the_horizon():
    env = gym.make('Bandit-v0', arms=3, probs=THETA, horizon=7)
    assert env.observation_space == gym.spaces.Discrete(1)
    assert env.action_space == gym.spaces.Discrete(3)
    obs, _ = env.reset(seed=0)
    assert obs == 0
    for t in range(1, 8):
        obs, reward, terminated, truncated, info = env.step(t % 3)
        assert obs == 0 and reward in (0.0, 1.0) and not terminated
        assert truncated == (t == 7)
    assert set(info) == set(bandit.INFO_KEYS)


def test_expected_regret_is_the_gap_and_sums_over_the_episode():
    env = BanditEnv(BanditConfig(arms=3, probs=THETA, horizon=10))
    env.reset(seed=3)
    total = 0.0
    for a in (0, 1, 2, 0):
        *_, info = env.step(a)
        total += 0.8 - THETA[a]
        assert info['expected_regret'] == pytest.approx(0.8 - THETA[a])
        assert info['cumulative_regret'] == pytest.approx(total)
        assert info['optimal'] == (a == 2)
    env.reset()   # a new episode on the same arms
    *_, info = env.step(1)
    assert info['cumulative_regret'] == pytest.approx(0.3)
    assert np.array_equal(env.unwrapped.theta, THETA)


def test_bernoulli_rewards_follow_theta():
    env = BanditEnv(BanditConfig(arms=3, probs=THETA, horizon=30000))
    env.reset(seed=1)
    rewards = np.array([[env.step(a)[1] for a in range(3)] for _ in range(10000)])
    assert np.allclose(rewards.mean(axis=0), THETA, atol=0.02)


def test_theta_is_drawn_from_the_seed_and_kept_across_episodes():
    def theta(seed):
        env = BanditEnv(BanditConfig(arms=5))
        env.reset(seed=seed)
        return env.theta
    assert np.array_equal(theta(4), theta(4))
    assert not np.array_equal(theta(4), theta(5))
    assert np.all((theta(4) >= 0) & (theta(4) <= 1))
    env = BanditEnv(BanditConfig(arms=5))
    env.reset(seed=4)
    first = env.theta
    env.step(0)
    env.reset()
    assert np.array_equal(env.theta, first)


def test_gaussian_arms_pay_theta_plus_noise():
    env = BanditEnv(BanditConfig(arms=2, probs=(-1.0, 2.0), distribution='gaussian',
                                 reward_std=0.5, horizon=10**6))
    env.reset(seed=0)
    rewards = np.array([env.step(1)[1] for _ in range(20000)])
    assert rewards.mean() == pytest.approx(2.0, abs=0.02)
    assert rewards.std() == pytest.approx(0.5, abs=0.02)


def test_drift_walks_theta_and_keeps_bernoulli_theta_in_the_unit_interval():
    env = BanditEnv(BanditConfig(arms=4, probs=(0.0, 0.5, 0.5, 1.0), drift=0.05,
                                 horizon=10**6))
    env.reset(seed=2)
    thetas = []
    for _ in range(2000):
        *_, info = env.step(1)
        thetas.append(env.theta)
        assert info['expected_regret'] >= 0.0
    thetas = np.array(thetas)
    assert np.all((thetas >= 0.0) & (thetas <= 1.0))
    steps = np.diff(thetas[:200, 1])
    assert 0.03 < steps.std() < 0.07
    # Stationary arms do not move.
    env = BanditEnv(BanditConfig(arms=3, probs=THETA))
    env.reset(seed=2)
    env.step(0)
    assert np.array_equal(env.theta, THETA)


def test_batched_arms_reproduce_each_seeded_env_exactly():
    for kw in ({'arms': 6}, {'arms': 6, 'distribution': 'gaussian', 'drift': 0.1},
               {'arms': 6, 'drift': 0.2}):
        config = BanditConfig(horizon=300, **kw)
        seeds = [11, 12, 13]
        actions = np.random.default_rng(0).integers(6, size=(300, 3))
        arms = seeded_arms(config, seeds, block=64)
        batch = [arms.pull(a) for a in actions]
        for r, seed in enumerate(seeds):
            env = BanditEnv(config)
            env.reset(seed=seed)
            for t in range(300):
                _, reward, _, _, info = env.step(int(actions[t, r]))
                assert reward == batch[t][0][r]
                assert info['expected_regret'] == batch[t][1][r]
            assert np.array_equal(env.theta, arms.theta[r])


@pytest.mark.parametrize('kw,name', [
    ({'arms': 0}, 'arms'), ({'probs': (0.5, 1.5), 'arms': 2}, 'probs'),
    ({'probs': (-0.1,), 'arms': 1}, 'probs'), ({'probs': (0.1, 0.2)}, 'probs'),
    ({'probs': ('a',), 'arms': 1}, 'probs'), ({'horizon': 0}, 'horizon'),
    ({'drift': -1.0}, 'drift'), ({'reward_std': 0.0}, 'reward_std'),
    ({'distribution': 'poisson'}, 'distribution')])
def test_bad_parameters_name_themselves(kw, name):
    with pytest.raises(ConfigError) as err:
        BanditConfig(**kw)
    assert err.value.name == name


def test_gaussian_means_may_lie_outside_the_unit_interval():
    assert BanditConfig(arms=2, probs=(-3, 4.5), distribution='gaussian').probs == (-3.0, 4.5)


def test_registry_and_description_hide_theta():
    entry = ENVIRONMENTS[bandit.ENV_ID]
    config = entry.config_cls(arms=3, probs=THETA)
    d = entry.describe(config, entry.make_vector(config, 2))
    assert d['action_space'] == {'type': 'Discrete', 'n': 3}
    assert d['observation_space'] == {'type': 'Discrete', 'n': 1}
    assert 'probs' not in d['parameters'] and '0.8' not in repr(d)
    assert STEP_INFO_TOPICS[bandit.ENV_ID] == 'regret'
