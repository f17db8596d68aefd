"""The evaluation sample (the first episodes each env started) against the exact value of the
policy it evaluates."""
import math

import numpy as np

from rl_agent_node.finite_horizon import policy_return
from rl_agent_node.planning import ValueIteration, ValueIterationConfig
from rl_bag.run_data import first_started, per_env
from rl_env_node.envs.frozen_lake import FrozenLakeConfig, make_frozen_lake, tabular_model
from rl_env_node.envs.frozen_lake_vector import FrozenLakeVectorEnv


def episodes_in_the_order_they_end(policy, num_envs, per_env_wanted, config, seed=0):
    """A fixed policy on ``num_envs`` envs stepped side by side, as the env node steps them,
    until every env has ended ``per_env_wanted`` episodes: every episode, in the order they
    ended."""
    env = FrozenLakeVectorEnv(num_envs, desc=list(config.rows), is_slippery=config.is_slippery,
                              max_episode_steps=config.max_episode_steps)
    state, _ = env.reset(seed=seed)
    episode = np.zeros(num_envs, dtype=np.int64)
    length = np.zeros(num_envs, dtype=np.int64)
    ended = []
    while episode.min() < per_env_wanted:
        state, reward, terminated, truncated, _ = env.step(policy[state])
        length += 1
        for i in np.flatnonzero(terminated | truncated):
            ended.append({'env_index': int(i), 'episode_id': int(episode[i]),
                          'return': float(reward[i]), 'length': int(length[i])})
            episode[i] += 1
            length[i] = 0
    return ended


def test_the_sample_of_256_envs_on_8x8_is_within_3_standard_errors_of_the_exact_value():
    config = FrozenLakeConfig(map_name='8x8', max_episode_steps=200)
    model = tabular_model(make_frozen_lake(config))
    # A fixed policy with short successes and long failures (truncations): the case where
    # taking the first episodes to end across envs favours successes.
    policy = ValueIteration(ValueIterationConfig(discount=0.99)).plan(model).policy
    exact = policy_return(model, policy, config.max_episode_steps)
    num_envs = 256
    count = per_env(1000, num_envs)
    assert count == 4
    ended = episodes_in_the_order_they_end(policy, num_envs, count, config)
    sample = first_started(ended, count, range(num_envs))
    assert len(sample) == count * num_envs
    assert {(r['env_index'], r['episode_id']) for r in sample} == \
        {(i, k) for i in range(num_envs) for k in range(count)}
    rate = np.mean([r['return'] > 0 for r in sample])
    se = math.sqrt(rate * (1 - rate) / len(sample))
    first_to_end = np.mean([r['return'] > 0 for r in ended[:1000]])
    print(f'exact {exact:.4f}; first {count} each env started {rate:.4f} ± {se:.4f}; '
          f'first 1000 to end {first_to_end:.4f}')
    assert abs(rate - exact) < 3 * se


def test_no_sample_while_an_env_has_finished_fewer():
    rows = [{'env_index': 0, 'episode_id': k, 'return': 1.0} for k in (2, 0, 1)] + \
        [{'env_index': 1, 'episode_id': 0, 'return': 0.0}]
    assert first_started(rows, 2, range(2)) is None
    assert [(r['env_index'], r['episode_id']) for r in first_started(rows, 1, range(2))] == \
        [(0, 0), (1, 0)]
    assert first_started(rows, 1, range(3)) is None          # env 2 ended none
