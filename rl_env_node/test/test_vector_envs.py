"""The vector envs are N Gymnasium envs stepped with array operations: step for step the same
as N separate single envs with the same seeds, through Gymnasium's own vector API."""
import gymnasium as gym
import numpy as np
import pytest

from rl_env_node.envs.bandit import BanditConfig, make_bandit, make_bandit_vector
from rl_env_node.envs.frozen_lake import (VECTOR_ID, FrozenLakeConfig, make_frozen_lake,
                                          make_frozen_lake_vector, tabular_model)

LAKES = [FrozenLakeConfig(), FrozenLakeConfig(map_name='8x8', max_episode_steps=200),
         FrozenLakeConfig(is_slippery=False, max_episode_steps=9),
         FrozenLakeConfig(desc=('SFH', 'FFF', 'HFG'), max_episode_steps=5)]


def step_both(vec, singles, actions):
    obs, reward, terminated, truncated, info = vec.step(actions)
    for i, env in enumerate(singles):
        s, r, te, tr, _ = env.step(int(actions[i]))
        assert (info['final_obs'][i], reward[i], terminated[i], truncated[i]) == (s, r, te, tr)
        assert info['_final_obs'][i] == (te or tr)
        if te or tr:
            s, _ = env.reset()
        assert obs[i] == s


@pytest.mark.parametrize('config', LAKES, ids=lambda c: f'{len(c.rows)}x{c.is_slippery}')
def test_frozen_lake_vector_is_n_single_envs_step_for_step(config):
    n = 6
    vec = make_frozen_lake_vector(config, n)
    singles = [make_frozen_lake(config) for _ in range(n)]
    obs, _ = vec.reset(seed=11)
    assert obs.tolist() == [e.reset(seed=11 + i)[0] for i, e in enumerate(singles)]
    rng = np.random.default_rng(0)
    for _ in range(3000):
        step_both(vec, singles, rng.integers(4, size=n))


def test_stepping_a_subset_leaves_the_others_where_they_are():
    config = LAKES[1]
    vec = make_frozen_lake_vector(config, 4).unwrapped
    singles = [make_frozen_lake(config) for _ in range(4)]
    vec.reset(seed=3)
    for i, e in enumerate(singles):
        e.reset(seed=3 + i)
    rng = np.random.default_rng(1)
    for _ in range(2000):
        rows = np.flatnonzero(rng.random(4) < 0.5)
        actions = rng.integers(4, size=rows.shape[0])
        before = vec.state.copy()
        obs, reward, terminated, truncated, info = vec.step_rows(rows, actions)
        others = np.setdiff1d(np.arange(4), rows)
        assert np.array_equal(vec.state[others], before[others])
        for j, i in enumerate(rows):
            s, r, te, tr, _ = singles[i].step(int(actions[j]))
            assert (info['final_obs'][j], reward[j], terminated[j], truncated[j]) == \
                (s, r, te, tr)
            if te or tr:
                s, _ = singles[i].reset()
            assert obs[j] == s


def test_transition_frequencies_match_the_model():
    """>= 10^5 sampled transitions of every (s, a) in proportion to P (summed duplicates)."""
    config = FrozenLakeConfig()
    vec = make_frozen_lake_vector(config, 1024).unwrapped
    model = tabular_model(vec)
    vec.reset(seed=0)
    counts = np.zeros((16, 4, 16))
    rng = np.random.default_rng(2)
    for _ in range(160):
        s = vec.state.copy()
        a = rng.integers(4, size=1024)
        vec.step(a)
        live = ~np.isin(s, np.flatnonzero(model.terminal))
        np.add.at(counts, (s[live], a[live], vec.reached[live]), 1)
    n = counts.sum(axis=2, keepdims=True)
    assert n.sum() >= 1e5
    seen = n[..., 0] > 200
    expected = model.transition * n
    # Each frequency within 5 standard deviations of its binomial expectation.
    sd = np.sqrt(np.maximum(expected * (1 - model.transition), 1e-9))
    assert np.all(np.abs(counts - expected)[seen] <= 5 * sd[seen] + 1)


def test_gymnasiums_own_vector_api_builds_it():
    vec = gym.make_vec(VECTOR_ID, num_envs=3, map_name='8x8', max_episode_steps=200)
    assert vec.num_envs == 3 and vec.metadata['autoreset_mode'] == gym.vector.AutoresetMode.SAME_STEP
    assert vec.single_observation_space.n == 64
    obs, _ = vec.reset(seed=5)
    again = gym.make_vec(VECTOR_ID, num_envs=3, map_name='8x8', max_episode_steps=200)
    assert np.array_equal(obs, again.reset(seed=5)[0])
    actions = np.array([1, 2, 3])
    for _ in range(50):
        a, b = vec.step(actions), again.step(actions)
        assert all(np.array_equal(x, y) for x, y in zip(a[:4], b[:4]))
    bandits = gym.make_vec('Bandit-v0', num_envs=4, arms=3, horizon=10)
    assert bandits.single_action_space.n == 3


@pytest.mark.parametrize('config', [
    BanditConfig(arms=4, horizon=40), BanditConfig(arms=3, distribution='gaussian', horizon=25),
    BanditConfig(arms=5, drift=0.05, horizon=30),
    BanditConfig(arms=3, distribution='gaussian', drift=0.2, reward_std=2.0, horizon=20)],
    ids=['bernoulli', 'gaussian', 'drift', 'gaussian-drift'])
def test_bandit_vector_is_n_single_bandits_pull_for_pull(config):
    n = 5
    vec = make_bandit_vector(config, n)
    singles = [make_bandit(config) for _ in range(n)]
    vec.reset(seed=21)
    for i, e in enumerate(singles):
        e.reset(seed=21 + i)
    assert np.allclose(vec.unwrapped.theta, [e.unwrapped.theta for e in singles])
    rng = np.random.default_rng(3)
    for _ in range(200):
        a = rng.integers(config.arms, size=n)
        _, reward, _, truncated, info = vec.step(a)
        for i, e in enumerate(singles):
            _, r, _, tr, single_info = e.step(int(a[i]))
            assert reward[i] == r and truncated[i] == tr
            assert info['cumulative_regret'][i] == single_info['cumulative_regret']
            if tr:
                e.reset()
