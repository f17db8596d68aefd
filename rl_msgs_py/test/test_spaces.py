"""The JSON form of Gymnasium spaces and the rows their values travel in (spaces.py)."""
import json
from collections import OrderedDict

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces as gs

from rl_msgs_py import contract, spaces
from rl_msgs_py.codec import ContractError

SPACES = {
    'discrete': gs.Discrete(16),
    'discrete_start': gs.Discrete(5, start=-2),
    'box': gs.Box(-np.inf, np.inf, (4,), np.float32),
    'box_bounds': gs.Box(np.array([-1.0, 0.0]), np.array([1.0, 2.5]), dtype=np.float64),
    'box_2d_uint8': gs.Box(0, 255, (2, 3), np.uint8),
    'box_scalar_shape': gs.Box(-2.0, 2.0, (1,), np.float32),
    'multidiscrete': gs.MultiDiscrete([3, 4, 2], start=[0, 1, -1]),
    'multidiscrete_2d': gs.MultiDiscrete(np.array([[2, 3], [4, 5]])),
    'multibinary': gs.MultiBinary(3),
    'multibinary_2d': gs.MultiBinary([2, 2]),
    'tuple': gs.Tuple((gs.Discrete(32), gs.Discrete(11), gs.Discrete(2))),
    'dict': gs.Dict(OrderedDict([('z', gs.Discrete(3)),
                                 ('a', gs.Box(-1, 1, (2,), np.float32))])),
    'nested': gs.Dict({'pos': gs.Tuple((gs.Discrete(4), gs.MultiBinary(2))),
                       'vel': gs.Box(-1, 1, (3,), np.float64)}),
}


@pytest.mark.parametrize('name', SPACES)
def test_json_rebuilds_the_exact_space(name):
    space = SPACES[name]
    body = json.loads(json.dumps(spaces.to_json(space)))   # what travels: plain JSON
    assert spaces.from_json(body) == space
    assert spaces.check(body) == spaces.flat_size(body) == len(spaces.field_names(body))


@pytest.mark.parametrize('name', SPACES)
def test_a_sample_survives_flatten_and_unflatten(name):
    space = SPACES[name]
    space.seed(3)
    body = spaces.to_json(space)
    for _ in range(5):
        value = space.sample()
        row = spaces.flatten(body, value)
        assert row.shape == (spaces.flat_size(body),)
        back = spaces.unflatten(body, row)
        assert space.contains(back), (value, back)
        assert np.array_equal(gs.flatten(space, back), gs.flatten(space, value))
        assert spaces.contains(body, row[None])[0]
        # Gymnasium's own flat vector (one-hot discrete parts) from our row.
        assert np.array_equal(spaces.to_gym_flat(body, row), gs.flatten(space, value))


def test_box_rows_are_gymnasiums_flatten():
    space = SPACES['box_2d_uint8']
    value = space.sample()
    assert np.array_equal(spaces.flatten(spaces.to_json(space), value), gs.flatten(space, value))


def test_batches_flatten_as_a_vector_env_gives_them():
    env = gym.make_vec('Blackjack-v1', num_envs=3, vectorization_mode='sync')
    obs, _ = env.reset(seed=1)
    body = spaces.to_json(env.single_observation_space)
    rows = spaces.flatten(body, obs, 3)
    assert rows.shape == (3, 3)
    assert np.array_equal(rows[:, 0], obs[0]) and np.array_equal(rows[:, 2], obs[2])
    back = spaces.unflatten(body, rows, batched=True)
    assert all(np.array_equal(a, b) for a, b in zip(back, obs))
    env.close()


def test_infinity_is_written_as_a_string_and_equal_bounds_as_one_number():
    body = spaces.to_json(gs.Box(-np.inf, np.inf, (4,), np.float32))
    assert body['low'] == '-inf' and body['high'] == 'inf'
    mixed = spaces.to_json(gs.Box(np.array([-np.inf, 0.0]), np.array([1.0, np.inf]),
                                      dtype=np.float64))
    assert mixed['low'] == ['-inf', 0] and mixed['high'] == [1, 'inf']
    json.dumps(mixed, allow_nan=False)   # valid JSON, no Infinity token


def test_field_names():
    assert spaces.field_names(spaces.to_json(gs.Discrete(16))) == ['observation']
    assert spaces.field_names(spaces.to_json(SPACES['box'])) == \
        list(contract.state_fields(4)[3:])
    assert spaces.field_names(spaces.to_json(SPACES['tuple'])) == \
        ['observation_0', 'observation_1', 'observation_2']
    assert spaces.field_names(spaces.to_json(SPACES['dict']), 'obs') == ['obs_z', 'obs_a_0',
                                                                         'obs_a_1']
    assert spaces.field_names(spaces.to_json(SPACES['box_2d_uint8']))[:2] == \
        ['observation_0_0', 'observation_0_1']


def test_dict_keys_keep_the_spaces_order():
    body = spaces.to_json(SPACES['dict'])
    assert list(body['spaces']) == ['z', 'a']
    assert list(json.loads(json.dumps(body))['spaces']) == ['z', 'a']
    assert list(spaces.from_json(body).spaces) == ['z', 'a']


def test_contains_checks_bounds_and_whole_numbers():
    body = spaces.to_json(gs.Tuple((gs.Discrete(3), gs.Box(-1, 1, (1,), np.float32))))
    rows = np.array([[2, 0.5], [3, 0.5], [1.5, 0.0], [0, 1.5], [0, np.nan]])
    assert spaces.contains(body, rows).tolist() == [True, False, False, False, False]


def test_is_discrete_and_describe():
    assert spaces.is_discrete(spaces.to_json(SPACES['tuple']))
    assert not spaces.is_discrete(spaces.to_json(SPACES['dict']))
    assert spaces.describe(spaces.to_json(SPACES['box'])) == 'Box(float32, [4])'
    assert spaces.describe(spaces.to_json(SPACES['tuple'])) == \
        'Tuple(Discrete(32), Discrete(11), Discrete(2))'


BAD = [
    ('not an object', 'x'),
    ('unknown type', {'type': 'Graph'}),
    ('Discrete without n', {'type': 'Discrete'}),
    ('Discrete n 0', {'type': 'Discrete', 'n': 0}),
    ('Discrete n a bool', {'type': 'Discrete', 'n': True}),
    ('Box without dtype', {'type': 'Box', 'shape': [2], 'low': 0, 'high': 1}),
    ('Box object dtype', {'type': 'Box', 'shape': [2], 'dtype': 'object', 'low': 0, 'high': 1}),
    ('Box bound count', {'type': 'Box', 'shape': [2], 'dtype': 'float32', 'low': [0],
                         'high': 1}),
    ('Box NaN-like bound', {'type': 'Box', 'shape': [2], 'dtype': 'float32', 'low': 'nan',
                            'high': 1}),
    ('huge Box', {'type': 'Box', 'shape': [1 << 20, 1 << 20], 'dtype': 'float32', 'low': 0,
                  'high': 1}),
    ('deep shape', {'type': 'Box', 'shape': [1] * 100, 'dtype': 'float32', 'low': 0,
                    'high': 1}),
    ('MultiDiscrete nvec 0', {'type': 'MultiDiscrete', 'nvec': [2, 0]}),
    ('MultiDiscrete start count', {'type': 'MultiDiscrete', 'nvec': [2, 2], 'start': [0]}),
    ('empty Tuple', {'type': 'Tuple', 'spaces': []}),
    ('Dict of a list', {'type': 'Dict', 'spaces': []}),
]


@pytest.mark.parametrize('body', [b for _, b in BAD], ids=[n for n, _ in BAD])
def test_a_bad_space_is_a_contract_error(body):
    with pytest.raises(ContractError):
        spaces.check(body)


def test_nesting_and_width_are_bounded_before_building():
    deep = {'type': 'Discrete', 'n': 2}
    for _ in range(spaces.MAX_DEPTH + 2):
        deep = {'type': 'Tuple', 'spaces': [deep]}
    with pytest.raises(ContractError, match='nested'):
        spaces.check(deep)
    wide = {'type': 'Tuple', 'spaces': [{'type': 'Discrete', 'n': 2}] * (spaces.MAX_COMPONENTS
                                                                          + 1)}
    with pytest.raises(ContractError, match='spaces'):
        spaces.check(wide)
    with pytest.raises(ContractError, match='columns'):
        spaces.check({'type': 'Box', 'shape': [10], 'dtype': 'float32', 'low': 0, 'high': 1},
                     max_size=4)
    with pytest.raises(ContractError, match='outside'):
        spaces.check({'type': 'Discrete', 'n': 100}, max_n=10)
