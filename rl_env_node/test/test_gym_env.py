"""The generic env path (any Gymnasium id, envs/gym_env.py) with the env server, no ROS."""
import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from rl_core.batches import make_action_batch
from rl_core.config import ConfigError
from rl_env_node.env_server import EnvServer
from rl_env_node.envs import frozen_lake, gym_env
from rl_env_node.envs.registry import entry_for
from rl_msgs_py import spaces

TOY = 'toy_registered_env:ToyCounter-v0'


def drive(server: EnvServer, sample, steps: int):
    """Answers every awaited state with ``sample(rows)`` for ``steps`` steps; every output."""
    outputs = list(server.start())
    log = []
    for _ in range(steps):
        out = outputs.pop(0)
        log.append(out)
        state = out.state
        waiting = state.step_id == server.step_id[state.env_index]
        waiting &= state.episode_id == server.episode_id[state.env_index]
        rows = state.env_index[waiting]
        actions = sample(len(rows))
        outputs += server.on_action(make_action_batch(
            rows, state.episode_id[waiting], state.step_id[waiting], actions, server.run_id))
    return log


def rows_of(log):
    return [(o.state.env_index.tolist(), o.state.episode_id.tolist(), o.state.step_id.tolist(),
             o.state.observation.tolist(),
             None if o.reward is None else (o.reward.reward.tolist(),
                                            o.reward.terminated.tolist(),
                                            o.reward.truncated.tolist())) for o in log]


def test_frozen_lake_through_the_generic_path_gives_the_fast_paths_rows():
    config = frozen_lake.FrozenLakeConfig()
    fast = EnvServer(frozen_lake.make_frozen_lake_vector(config, 4), 7, 1)
    generic_id = 'gymnasium.envs.toy_text:FrozenLake-v1'
    entry = entry_for(generic_id)
    assert entry.config_cls is gym_env.GymConfig
    generic_env = entry.make_vector(gym_env.GymConfig(max_episode_steps=100), 4)
    generic = EnvServer(generic_env, 7, 1)
    a, b = np.random.default_rng(3), np.random.default_rng(3)
    fast_log = drive(fast, lambda n: a.integers(4, size=n), 400)
    generic_log = drive(generic, lambda n: b.integers(4, size=n), 400)
    assert rows_of(fast_log) == rows_of(generic_log)
    assert fast.counters['episodes'] == generic.counters['episodes'] > 20
    model = entry.model(generic_env)
    assert np.array_equal(model.transition, frozen_lake.tabular_model(fast.env).transition)


SYNC_IDS = ['CliffWalking-v1', 'Taxi-v4', 'Blackjack-v1', 'Pendulum-v1', 'MountainCar-v0', TOY,
            'toy_registered_env:ToyMover-v0']


@pytest.mark.parametrize('env_id', SYNC_IDS)
def test_rows_are_sync_vector_env_same_step_rows(env_id):
    """Stepped with the same actions, each env gives the rows of Gymnasium's SyncVectorEnv in
    SAME_STEP autoreset mode, flattened: observations, rewards, terminations, truncations and
    final observations."""
    n, steps = 3, 300
    rows_env = gym_env.GymRows(env_id, n, max_episode_steps=20 if 'Cliff' in env_id else None)
    ref = gym.make_vec(gym_env.resolve(env_id), num_envs=n, vectorization_mode='sync',
                       vector_kwargs={'autoreset_mode': AutoresetMode.SAME_STEP},
                       **({'max_episode_steps': 20} if 'Cliff' in env_id else {}))
    obs_json = rows_env.observation_json
    assert obs_json == spaces.to_json(ref.single_observation_space)
    mine, _ = rows_env.reset(seed=11)
    theirs, _ = ref.reset(seed=11)
    assert np.array_equal(mine, spaces.flatten(obs_json, theirs, n))
    ref.single_action_space.seed(5)
    ended = 0
    for _ in range(steps):
        actions = [ref.single_action_space.sample() for _ in range(n)]
        batch = np.stack([np.asarray(a) for a in actions])
        obs, reward, term, trunc, info = rows_env.step_rows(
            np.arange(n), spaces.flatten(rows_env.action_json, batch, n))
        r_obs, r_reward, r_term, r_trunc, r_info = ref.step(batch)
        assert np.array_equal(obs, spaces.flatten(obs_json, r_obs, n))
        assert np.allclose(reward, r_reward) and np.array_equal(term, r_term) \
            and np.array_equal(trunc, r_trunc)
        if r_info.get('_final_obs', np.zeros(n, bool)).any():
            done = r_info['_final_obs']
            assert np.array_equal(info['_final_obs'], done)
            for i in np.flatnonzero(done):
                assert np.array_equal(info['final_obs'][i],
                                      spaces.flatten(obs_json, r_info['final_obs'][i]))
            ended += int(done.sum())
    assert ended > 0
    ref.close()
    rows_env.close()


def test_cartpole_takes_its_vector_entry_point_and_one_env_is_its_episodes():
    env = gym_env.GymRows('CartPole-v1', 1)
    assert env.vector is not None and env.observation_size == 4
    ref = gym.make_vec('CartPole-v1', num_envs=1, vectorization_mode='vector_entry_point')
    assert ref.metadata['autoreset_mode'] == AutoresetMode.NEXT_STEP
    mine, _ = env.reset(seed=2)
    theirs, _ = ref.reset(seed=2)
    assert np.array_equal(mine, theirs)
    rng = np.random.default_rng(0)
    episodes = 0
    for _ in range(400):
        a = int(rng.integers(2))
        obs, reward, term, trunc, info = env.step_rows(np.array([0]), np.array([a]))
        r_obs, r_reward, r_term, r_trunc, _ = ref.step(np.array([a]))
        assert np.array_equal(info['final_obs'], r_obs) and reward[0] == r_reward[0]
        assert term[0] == r_term[0] and trunc[0] == r_trunc[0]
        if term[0] or trunc[0]:
            episodes += 1
            r_obs, *_ = ref.step(np.array([0]))   # its next step is the reset
            assert np.array_equal(obs, r_obs)
    assert episodes > 5


def test_cartpole_rows_not_stepped_stay_where_they_are():
    env = gym_env.GymRows('CartPole-v1', 4)
    obs, _ = env.reset(seed=0)
    before = obs.copy()
    out, *_ = env.step_rows(np.array([1, 3]), np.array([1, 0]))
    after = env.vector.env.state.T
    assert np.array_equal(after[[0, 2]].astype(np.float32), before[[0, 2]].astype(np.float32))
    assert not np.array_equal(out, before[[1, 3]])


def test_continuous_actions_are_checked_against_the_box():
    env = gym_env.GymRows('Pendulum-v1', 2)
    assert env.continuous and env.action_json['type'] == 'Box'
    server = EnvServer(env, 0, 9)
    (out,) = server.start()
    actions = np.array([[1.5], [2.5]])   # the second beyond high = 2
    (stepped,) = server.on_action(make_action_batch([0, 1], 0, 0, actions, 9))
    assert stepped.state.env_index.tolist() == [0]
    assert server.counters['rejected_out_of_range'] == 1


def test_a_tuple_observation_travels_as_its_columns():
    env = gym_env.GymRows('Blackjack-v1', 2)
    assert env.observation_size == 3
    server = EnvServer(env, 0, 9)
    (out,) = server.start()
    assert out.state.observation.shape == (2, 3)
    value = spaces.unflatten(env.observation_json, out.state.observation[0])
    assert env.single_observation_space.contains(value)


def test_the_description_carries_the_spec_and_both_spaces():
    config = gym_env.GymConfig()
    env = gym_env.GymRows('MountainCar-v0', 1)
    d = gym_env.describe(config, env)
    assert d['env_spec'] == {'id': 'MountainCar-v0', 'kwargs': {}, 'max_episode_steps': 200,
                             'reward_threshold': -110.0, 'vectorization': 'sync'}
    assert spaces.from_json(d['observation_space']) == env.single_observation_space
    assert d['observation_fields'] == ['observation_0', 'observation_1']
    cliff = gym_env.describe(config, gym_env.GymRows('CliffWalking-v1', 1))
    assert 'max_episode_steps' not in cliff['parameters']   # the spec has no limit


MOVES = {'LEFT': (0, -1), 'RIGHT': (0, 1), 'UP': (-1, 0), 'DOWN': (1, 0),
         'WEST': (0, -1), 'EAST': (0, 1), 'NORTH': (-1, 0), 'SOUTH': (1, 0)}


@pytest.mark.parametrize('env_id,kwargs,state', [
    ('FrozenLake-v1', {'is_slippery': False}, 6), ('CliffWalking-v1', {}, 13),
    ('Taxi-v4', {}, 20 * 12 + 3)])    # Taxi: cell 12 (row 2, column 2), a state of that cell
def test_a_named_move_of_a_grid_env_goes_where_its_name_says(env_id, kwargs, state):
    """On the env's own dynamics (its ``P``), from a cell with four open sides."""
    env = gym_env.GymRows(env_id, 1, kwargs)
    d = gym_env.describe(gym_env.GymConfig(), env)
    width = len(d['map'][0])
    per_cell = d['observation_space']['n'] // (len(d['map']) * width)
    row, column = divmod(state // per_cell, width)
    moved = 0
    for action, name in enumerate(d['action_names']):
        if name not in MOVES:
            continue                # Taxi's PICKUP and DROPOFF
        [(_, next_state, _, _)] = env.unwrapped.P[state][action]
        assert divmod(next_state // per_cell, width) == (row + MOVES[name][0],
                                                         column + MOVES[name][1]), name
        moved += 1
    assert moved == 4


def test_models_of_toy_text_envs_and_none_elsewhere():
    for env_id, n_s in (('CliffWalking-v1', 48), ('Taxi-v4', 500)):
        model = gym_env.model(gym_env.GymRows(env_id, 1))
        assert model.n_states == n_s and np.allclose(model.transition.sum(axis=2), 1.0)
    assert gym_env.model(gym_env.GymRows('MountainCar-v0', 1)) is None


@pytest.mark.parametrize('env_id, kwargs, parameter', [
    ('NoSuchEnv-v0', '{}', 'env_id'),
    ('no_such_module:Foo-v0', '{}', 'env_id'),
    ('FrozenLake-v1x', '{}', 'env_id'),
    ('CliffWalking-v1', '[1, 2]', 'env_kwargs'),
    ('CliffWalking-v1', '{bad: [', 'env_kwargs'),
    ('CliffWalking-v1', '{"no_such_kwarg": 1}', 'env_kwargs'),
])
def test_bad_ids_and_kwargs_name_the_parameter(env_id, kwargs, parameter):
    with pytest.raises(ConfigError) as info:
        config = gym_env.GymConfig(env_kwargs=kwargs)
        config.validate()
        entry_for(env_id).make_vector(config, 1)
    assert info.value.name == parameter


def test_env_kwargs_reach_gym_make():
    config = gym_env.GymConfig(env_kwargs='{map_name: 8x8, is_slippery: false}')
    env = entry_for('gymnasium.envs.toy_text:FrozenLake-v1').make_vector(config, 1)
    assert env.observation_json['n'] == 64
    assert gym_env.describe(config, env)['env_spec']['kwargs'] == {'map_name': '8x8',
                                                                   'is_slippery': False}


def test_multidiscrete_actions_travel_as_integer_columns():
    """ToyMover's action is MultiDiscrete([3, 3], start=-1): two integer columns on `action`,
    each checked against its range."""
    from rl_msgs_py import codec
    env = gym_env.GymRows('toy_registered_env:ToyMover-v0', 2)
    assert env.action_size == 2 and not env.continuous
    server = EnvServer(env, 0, 9)
    (out,) = server.start()
    wire = codec.encode_action_raw(make_action_batch([0, 1], 0, 0, [[1, 1], [2, 0]], 9))
    batch = codec.decode_action(wire, 2, action_size=2)
    assert batch.action.tolist() == [[1, 1], [2, 0]]
    (stepped,) = server.on_action(batch)
    assert stepped.state.env_index.tolist() == [0]            # (2, 0): 2 is beyond 1
    assert server.counters['rejected_out_of_range'] == 1
    assert (stepped.state.observation[0] == out.state.observation[0] + 1).all()


def test_async_workers_give_the_sync_rows():
    """vectorization async (AsyncVectorEnv's worker processes) serves the same rows as the
    default, subsets of rows included."""
    env_id = 'Blackjack-v1'
    sync = EnvServer(gym_env.GymRows(env_id, 2), 4, 1)
    workers = gym_env.GymRows(env_id, 2, vectorization='async')
    assert gym_env.describe(gym_env.GymConfig(), workers)['env_spec']['vectorization'] == \
        'async'
    parallel = EnvServer(workers, 4, 1)
    a, b = np.random.default_rng(1), np.random.default_rng(1)
    n_actions = workers.action_json['n']
    try:
        assert rows_of(drive(sync, lambda n: a.integers(n_actions, size=n), 150)) == \
            rows_of(drive(parallel, lambda n: b.integers(n_actions, size=n), 150))
        (out,) = parallel.on_action(make_action_batch(   # one row of two
            [1], parallel.episode_id[1], parallel.step_id[1], [0], 1))
        assert out.state.env_index[0] == 1
    finally:
        workers.close()


def test_cliff_walking_is_described_with_its_grid_for_the_live_view():
    """The map of the live view (the description's ``map``) from the env itself: its start,
    its goal (the one terminal state of the model) and its cliff (every move into it pays
    -100 and goes back to the start)."""
    from rl_msgs_py import view_codec

    env = gym_env.GymRows('CliffWalking-v1', 2)
    grid = gym_env.describe(gym_env.GymConfig(), env)['map']
    assert grid == ['F' * 12] * 3 + ['S' + 'H' * 10 + 'G']
    model = gym_env.model(env)
    cells = ''.join(grid)
    assert cells.index('S') == model.start and [cells.index('G')] == \
        np.flatnonzero(model.terminal).tolist()
    base = env.unwrapped
    into_cliff = {nxt for s in base.P for a in base.P[s] for _, nxt_, r, _ in base.P[s][a]
                  for nxt in [int(s + (-12, 1, 12, -1)[a])] if r == -100 and nxt < 48}
    assert into_cliff == {i for i, c in enumerate(cells) if c == 'H'}
    # What the env node publishes from it: the grid, and where its two envs stand.
    occupancy = view_codec.encode_map(grid)
    assert (occupancy.info.width, occupancy.info.height) == (12, 4)
    markers = view_codec.encode_env_markers(grid, [36, 36])
    assert sum(len(m.points) for m in markers.markers) == 1   # both at the start: one sphere



def test_taxi_is_described_on_its_5x5_grid_and_its_envs_drawn_on_their_cells():
    """500 states on 25 cells: a state's leading factor is the taxi's cell (the contract's map
    rule, view_codec.states_per_cell), so each env is drawn where its taxi is."""
    from rl_msgs_py import codec, view_codec

    env = gym_env.GymRows('Taxi-v4', 3)
    description = gym_env.describe(gym_env.GymConfig(), env)
    grid = description['map']
    assert grid == ['GFFFG', 'FFFFF', 'FFFFF', 'FFFFF', 'GFFGF']   # depots R, G, Y, B
    assert view_codec.states_per_cell(grid, 500) == 20
    codec.decode_description(codec.encode_description(dict(description, run_id=1, node='/e',
                                                           num_envs=3)))
    rows, _ = env.reset(seed=4)
    base = env.envs[0].unwrapped
    for state in rows[:, 0].astype(int).tolist():
        taxi_row, taxi_col, _, _ = base.decode(state)
        markers = view_codec.encode_env_markers(grid, [state], n_states=500)
        (point,) = [p for m in markers.markers for p in m.points]
        assert view_codec.cell_center(taxi_row * 5 + taxi_col, (5, 5)) == (point.x, point.y)
