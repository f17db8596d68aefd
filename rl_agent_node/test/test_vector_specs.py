"""What a learner over observation vectors reads of an env's description (its spaces, in the
contract's JSON), and how it refuses an env it cannot serve, naming the space."""
import re

import numpy as np
import pytest

from rl_agent_node.algorithms import ALGORITHMS, DescriptionError, build_algorithm, env_spec

BOX4 = {'type': 'Box', 'shape': [4], 'dtype': 'float32', 'low': '-inf', 'high': 'inf'}
CARTPOLE = {'env_id': 'CartPole-v1', 'observation_space': BOX4,
            'action_space': {'type': 'Discrete', 'n': 2, 'start': 0}}
PENDULUM = {'env_id': 'Pendulum-v1',
            'observation_space': {'type': 'Box', 'shape': [3], 'dtype': 'float32',
                                  'low': [-1, -1, -8], 'high': [1, 1, 8]},
            'action_space': {'type': 'Box', 'shape': [1], 'dtype': 'float32', 'low': -2,
                             'high': 2}}
FROZEN_LAKE = {'env_id': 'FrozenLake-v1',
               'observation_space': {'type': 'Discrete', 'n': 16, 'start': 0},
               'action_space': {'type': 'Discrete', 'n': 4, 'start': 0}}


def test_a_box_observation_and_discrete_actions():
    spec = env_spec('dqn', CARTPOLE, ALGORITHMS['dqn'].config_cls())
    assert (spec.observation_size, spec.n_actions, spec.action_size) == (4, 2, None)
    assert spec.actions == 2 and spec.n_states is None


def test_box_actions_with_their_bounds():
    spec = env_spec('ppo', PENDULUM, ALGORITHMS['ppo'].config_cls())
    assert (spec.observation_size, spec.action_size) == (3, 1)
    low, high = spec.actions
    assert low.tolist() == [-2.0] and high.tolist() == [2.0]
    ppo = build_algorithm('ppo', ALGORITHMS['ppo'].config_cls(), PENDULUM, 0, 2)
    actions = ppo.act(np.arange(2), np.zeros((2, 3)), True)
    assert actions.shape == (2, 1) and np.all(np.abs(actions) <= 2.0)


@pytest.mark.parametrize('algorithm, description, words', [
    ('dqn', PENDULUM, 'dqn takes Discrete actions (from 0); Pendulum-v1 has Box(float32, [1]) '
                      'actions'),
    ('td3', CARTPOLE, 'td3 takes Box actions; CartPole-v1 has Discrete(2) actions'),
    ('ppo', FROZEN_LAKE, 'ppo learns from Box observations; FrozenLake-v1 has Discrete(16) '
                         'observations'),
    ('q_learning', CARTPOLE, 'tabular algorithms need Discrete observation and action spaces'),
    ('dqn', dict(CARTPOLE, action_space={'type': 'Discrete', 'n': 2, 'start': 1}),
     'has Discrete(2, start=1) actions'),
])
def test_an_algorithm_refuses_a_space_it_cannot_handle_naming_it(algorithm, description,
                                                                 words):
    with pytest.raises(DescriptionError, match=re.escape(words)):
        build_algorithm(algorithm, ALGORITHMS[algorithm].config_cls(), description, 0, 1)


def test_td3_refuses_unbounded_actions_naming_the_env():
    unbounded = dict(PENDULUM, action_space=dict(PENDULUM['action_space'], high='inf'))
    with pytest.raises(DescriptionError, match='td3 cannot serve Pendulum-v1: td3 needs '
                                               'finite bounds'):
        build_algorithm('td3', ALGORITHMS['td3'].config_cls(), unbounded, 0, 1)


def test_the_a3c_worker_reads_the_space_its_inputs_say():
    config_cls = ALGORITHMS['a3c_worker'].config_cls
    vector = config_cls(inputs='vector', hidden_units=8)
    spec = env_spec('a3c_worker', CARTPOLE, vector)
    assert (spec.observation_size, spec.n_actions, spec.action_size) == (4, 2, None)
    worker = build_algorithm('a3c_worker', vector, CARTPOLE, 0, 2)
    assert worker.n_states == 4 and worker.table().shape == (0, 2)
    assert env_spec('a3c_worker', FROZEN_LAKE, config_cls()).n_states == 16
    with pytest.raises(DescriptionError, match=re.escape('a3c_worker with inputs: vector')):
        env_spec('a3c_worker', CARTPOLE, config_cls())      # one-hot inputs: a state index
    with pytest.raises(DescriptionError, match='a3c_worker learns from Box observations'):
        env_spec('a3c_worker', FROZEN_LAKE, vector)
    with pytest.raises(DescriptionError, match='a3c_worker takes Discrete actions'):
        env_spec('a3c_worker', PENDULUM, vector)
