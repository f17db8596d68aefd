"""Foreign descriptions and models cannot crash or bloat a reader: every field is checked, with
bounds, before anything is built from it; whatever the bytes, the decoders raise ContractError
only."""
import json

import numpy as np
import pytest
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String

from rl_msgs_py import codec, contract
from rl_msgs_py.codec import ContractError, DescriptionLimits
from rl_msgs_py.model_codec import decode_model, encode_model
from rl_core.tabular_model import TabularModel

FROZEN_LAKE = {
    'env_id': 'FrozenLake-v1', 'run_id': 12345, 'node': '/lab/env_node', 'seed': 0,
    'num_envs': 4, 'max_rows': 4, 'lanes': 1, 'observation_size': 1,
    'observation_space': {'type': 'Discrete', 'n': 16},
    'action_space': {'type': 'Discrete', 'n': 4},
    'action_names': ['LEFT', 'DOWN', 'RIGHT', 'UP'], 'map': ['SFFF', 'FHFH', 'FFFH', 'HFFG'],
    'parameters': {'max_episode_steps': 100}, 'node_parameters': {}, 'model': True,
    'autoreset': 'same_step', 'fields': {}, 'header': {}}
BANDIT = dict(FROZEN_LAKE, env_id='Bandit-v0', observation_space={'type': 'Discrete', 'n': 1},
              action_space={'type': 'Discrete', 'n': 3}, action_names=['a', 'b', 'c'],
              reward_range=[None, None], map=None, model=False)


def message(body) -> String:
    return String(data=json.dumps(dict(body, contract_version=contract.CONTRACT_VERSION)))


@pytest.mark.parametrize('body', [FROZEN_LAKE, BANDIT])
def test_what_the_env_nodes_publish_passes(body):
    assert codec.decode_description(message(body), run=True)['run_id'] == 12345


@pytest.mark.parametrize('change, words', [
    ({'num_envs': -1}, 'num_envs -1 outside'),                  # was a ValueError, exit 1
    ({'num_envs': 10 ** 12}, 'num_envs 1000000000000 outside'),  # was a MemoryError
    ({'num_envs': 1e12}, 'num_envs .* not a whole number'),
    ({'num_envs': True}, 'not a whole number'),
    ({'observation_space': 'x'}, 'observation_space must be an object'),  # an AttributeError
    ({'observation_space': {'type': 'Discrete'}}, 'Discrete without n'),
    ({'observation_space': {'type': 'Discrete', 'n': 2 ** 40}}, 'outside'),
    ({'action_space': {'type': 'Discrete', 'n': 0}}, 'outside'),
    ({'observation_space': {'type': 'Discrete', 'n': 2 ** 20},
      'action_space': {'type': 'Discrete', 'n': 100}, 'map': None, 'action_names': None},
     'exceeds'),
    ({'num_envs': 65536, 'max_rows': 65536, 'action_space': {'type': 'Discrete', 'n': 1000},
      'action_names': None}, 'exceeds'),
    ({'run_id': -3}, 'run_id'), ({'run_id': 2 ** 52}, 'run_id'), ({'run_id': '7'}, 'run_id'),
    ({'node': 7}, 'node'), ({'node': 'n' * 300}, 'node'),
    ({'lanes': 5}, 'lanes'),
    ({'map': ['SF', 'HGX']}, 'map'), ({'map': 'SFFF'}, 'map'), ({'map': ['SFH']}, 'cells'),
    ({'action_names': ['a']}, 'action_names'), ({'action_names': [1, 2, 3, 4]}, 'action name'),
    ({'reward_range': [1, 0]}, 'reward_range'), ({'reward_range': 'x'}, 'reward_range'),
    ({'parameters': []}, 'parameters'), ({'parameters': {'max_episode_steps': 0}}, 'steps'),
    ({'model': 'yes'}, 'model'),
    ({'run_id': None}, 'without run_id'), ({'action_space': None}, 'without action_space'),
])
def test_every_field_is_checked_before_use(change, words):
    with pytest.raises(ContractError, match=words):
        codec.decode_description(message(dict(FROZEN_LAKE, **change)), run=True)


def test_limits_are_the_readers_to_set():
    small = DescriptionLimits(num_envs=2)
    with pytest.raises(ContractError, match=r'outside \[1, 2\]'):
        codec.decode_description(message(FROZEN_LAKE), small, run=True)


def test_another_space_type_is_the_readers_to_refuse():
    """A Box space is a description of its own kind of env, not a broken one: it passes, and
    an agent that needs Discrete refuses the run (rl_agent_node's algorithm spec)."""
    body = dict(FROZEN_LAKE, observation_space={'type': 'Box', 'shape': [3],
                                                'dtype': 'float32', 'low': -1, 'high': 1},
                observation_size=3, map=None)
    assert codec.decode_description(message(body), run=True)['observation_space']['type'] == 'Box'


@pytest.mark.parametrize('data', [
    '{oops', '[1, 2]', '"x"', '[' * 100_000 + ']' * 100_000, '{"a": ' + '9' * 5000 + '}',
    'x' * (contract.MAX_DESCRIPTION_BYTES + 1), '{"contract_version": 999}'])
def test_whatever_the_text_only_contract_errors(data):
    with pytest.raises(ContractError):
        codec.decode_description(String(data=data))


def model_message(n_states: int, n_actions: int, rows: np.ndarray) -> Float64MultiArray:
    msg = Float64MultiArray()
    msg.layout.dim = [
        MultiArrayDimension(label=contract.MODEL_AXIS, size=len(rows), stride=len(rows) * 6),
        MultiArrayDimension(label=','.join(contract.MODEL_FIELDS), size=6, stride=6)]
    msg.layout.data_offset = 3
    msg.data = [float(n_states), float(n_actions), 0.0] + rows.ravel().tolist()
    return msg


def test_a_model_bomb_is_refused_before_any_allocation():
    """A model message that declares 10,000 states and no rows: a dense decode would have
    allocated two 10,000 x 1 x 10,000 arrays before finding out."""
    with pytest.raises(ContractError, match='exceeds the limits'):
        decode_model(model_message(10_000, 1, np.zeros((0, 6))))
    # within the limits, still too few rows for the states it declares
    with pytest.raises(ContractError, match='each state-action needs at least one'):
        decode_model(model_message(2000, 1, np.zeros((0, 6))))


def test_a_model_within_the_limits_still_decodes():
    transition = np.zeros((3, 2, 3))
    transition[:, :, 0] = 1.0
    model = TabularModel(transition, np.zeros_like(transition), np.zeros(3, bool), 0)
    back = decode_model(encode_model(model), DescriptionLimits(states=3, table_entries=18))
    assert np.array_equal(back.transition, transition)
    with pytest.raises(ContractError, match='exceeds'):
        decode_model(encode_model(model), DescriptionLimits(states=2))
