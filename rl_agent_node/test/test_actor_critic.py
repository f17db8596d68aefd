"""The actor-critic network: exact gradients, n-step returns, clipping, optimizers, flat form."""
import numpy as np
import pytest

from rl_agent_node.a3c import ActorCriticWorker
from rl_agent_node.actor_critic import (
    ActorCriticConfig, SGD, SharedRMSProp, clip_by_global_norm, flatten, global_norm,
    initial_parameters, loss_and_gradients, make_network, n_step_returns, parameter_shapes,
    policy_and_values, unflatten)
from rl_core.batches import Transitions
from rl_core.config import ConfigError

N_STATES, N_ACTIONS = 6, 3


def random_parameters(config, seed=5):
    rng = np.random.default_rng(seed)
    return {name: rng.normal(size=shape)
            for name, shape in parameter_shapes(config, N_STATES, N_ACTIONS).items()}


def numeric_gradient(params, states, actions, returns, advantages, beta, c, h=1e-6):
    """Central differences of the loss with returns and advantages held fixed."""
    grads = {}
    for name, array in params.items():
        grads[name] = np.zeros_like(array)
        for index in np.ndindex(array.shape):
            moved = {k: v.copy() for k, v in params.items()}
            moved[name][index] += h
            up = loss_and_gradients(moved, states, actions, returns, beta, c, advantages)[0]
            moved[name][index] -= 2 * h
            down = loss_and_gradients(moved, states, actions, returns, beta, c, advantages)[0]
            grads[name][index] = (up - down) / (2 * h)
    return grads


LAYOUTS = [(0, False), (0, True), (4, False), (4, True)]


@pytest.mark.parametrize('hidden_units, use_bias', LAYOUTS)
def test_analytic_gradient_matches_finite_differences(hidden_units, use_bias):
    config = ActorCriticConfig(hidden_units=hidden_units, use_bias=use_bias)
    params = random_parameters(config)
    states = np.array([0, 3, 3, 5, 1])      # a repeated state exercises the row accumulation
    actions = np.array([2, 0, 1, 1, 2])
    returns = np.random.default_rng(6).normal(size=5)
    advantages = returns - policy_and_values(params, states)[1]
    _, grads, _ = loss_and_gradients(params, states, actions, returns, 0.3, 0.7)
    assert list(grads) == list(params)
    expected = numeric_gradient(params, states, actions, returns, advantages, 0.3, 0.7)
    for name in params:
        assert np.allclose(grads[name], expected[name], atol=1e-7, rtol=1e-5), name


@pytest.mark.parametrize('hidden_units, use_bias', LAYOUTS)
def test_worker_gradient_over_a_truncated_and_a_terminated_segment(hidden_units, use_bias):
    """The worker's queued gradient is the finite-difference gradient of the loss over both
    segments, with returns bootstrapped from V on truncation and from 0 on termination."""
    gamma = 0.9
    config = ActorCriticConfig(hidden_units=hidden_units, use_bias=use_bias, discount=gamma,
                               n_steps=5, entropy_coef=0.2, value_coef=0.6, max_grad_norm=0.0)
    params = random_parameters(config)
    worker = ActorCriticWorker(config, N_STATES, N_ACTIONS, seed=0, rows=(0, 1))
    worker.set_parameters(params, version=3)
    # Row 0: 0 -> 1 -> 4, truncated at 4; row 1: 2 -> 5, terminated at 5.
    worker.learn(Transitions.of([0, 1], [0, 2], [1, 2], [0.5, 0.0], [1, 5], False))
    worker.learn(Transitions.of([0, 1], [1, 5], [0, 1], [0.0, 1.0], [4, 3],
                                [False, True], [True, False]))
    [gradient] = worker.take_gradients()
    assert gradient.version == 3 and gradient.transitions == 4
    v4 = policy_and_values(params, [4])[1][0]
    states, actions = [0, 1, 2, 5], [1, 0, 2, 1]
    returns = np.array([0.5 + gamma * gamma * v4, gamma * v4, gamma * 1.0, 1.0])
    advantages = returns - policy_and_values(params, states)[1]
    expected = numeric_gradient(params, states, actions, returns, advantages, 0.2, 0.6)
    for name in params:
        assert np.allclose(gradient.arrays[name], expected[name], atol=1e-7, rtol=1e-5), name


def test_n_step_returns_by_hand():
    rewards, gamma, v_last = [1.0, 0.0, 2.0], 0.5, 4.0
    # Terminated: nothing follows the last step.
    assert n_step_returns(rewards, 0.0, gamma).tolist() == [1.5, 1.0, 2.0]
    # Truncated or unfinished: the value of the state reached stands in for the rest.
    assert n_step_returns(rewards, v_last, gamma).tolist() == [2.0, 2.0, 4.0]


@pytest.mark.parametrize('terminated, truncated, n_steps, bootstrap', [
    (True, False, 5, 0.0),       # the episode ended at a hole or the goal
    (True, True, 5, 0.0),        # the goal on the last allowed step: termination wins
    (False, True, 5, 4.0),       # the step limit cut the episode
    (False, False, 3, 4.0),      # the segment is full, the episode goes on
])
def test_worker_bootstraps_a_three_step_segment_by_how_it_ended(terminated, truncated,
                                                                n_steps, bootstrap):
    config = ActorCriticConfig(discount=0.5, n_steps=n_steps, max_grad_norm=0.0)
    params = random_parameters(config)
    params['w_value'][4, 0] = 4.0                # V of the state the segment ends in
    worker = ActorCriticWorker(config, N_STATES, N_ACTIONS, seed=0, rows=(7,))
    worker.set_parameters(params, version=0)
    for s, a, r, s2, last in ((0, 1, 1.0, 1, False), (1, 2, 0.0, 2, False),
                              (2, 0, 2.0, 4, True)):
        worker.learn(Transitions.of(7, s, a, r, s2, terminated and last, truncated and last))
    [gradient] = worker.take_gradients()
    returns = n_step_returns([1.0, 0.0, 2.0], bootstrap, 0.5)
    expected = loss_and_gradients(params, [0, 1, 2], [1, 2, 0], returns, config.entropy_coef,
                                  config.value_coef)[1]
    for name in params:
        assert np.allclose(gradient.arrays[name], expected[name]), name


def test_clipping_by_global_norm():
    arrays = {'w_policy': np.array([[3.0]]), 'w_value': np.array([[4.0]])}    # norm 5
    clipped, norm = clip_by_global_norm(arrays, 1.0)
    assert norm == 5.0 and global_norm(clipped) == pytest.approx(1.0)
    assert clipped['w_policy'][0, 0] == pytest.approx(0.6)    # the direction is kept
    assert clip_by_global_norm(arrays, 10.0)[0] is arrays
    assert clip_by_global_norm(arrays, 0.0)[0] is arrays      # 0 switches clipping off


def test_worker_clips_its_gradient():
    config = ActorCriticConfig(max_grad_norm=0.01, value_coef=10.0)
    worker = ActorCriticWorker(config, N_STATES, N_ACTIONS, seed=0, rows=(0,))
    worker.set_parameters(random_parameters(config), 0)
    worker.learn(Transitions.of(0, 0, 0, 50.0, 1, True))
    [gradient] = worker.take_gradients()
    assert worker.last_stats['gradient_norm'] > 0.01
    assert global_norm(gradient.arrays) == pytest.approx(0.01)


def test_rmsprop_steps_by_hand():
    config = ActorCriticConfig(optimizer='rmsprop', learning_rate=0.1, rmsprop_decay=0.9,
                               rmsprop_eps=0.01)
    optimizer = SharedRMSProp(config, {'w_policy': (1, 1)})
    params = {'w_policy': np.array([[1.0]])}
    optimizer.step(params, {'w_policy': np.array([[2.0]])})
    # g = 0.9 * 0 + 0.1 * 2^2 = 0.4;  theta = 1 - 0.1 * 2 / sqrt(0.4 + 0.01)
    assert optimizer.state['w_policy'][0, 0] == pytest.approx(0.4)
    theta = 1.0 - 0.1 * 2.0 / np.sqrt(0.41)
    assert params['w_policy'][0, 0] == pytest.approx(theta)
    optimizer.step(params, {'w_policy': np.array([[-1.0]])})
    # g = 0.9 * 0.4 + 0.1 * 1 = 0.46
    assert optimizer.state['w_policy'][0, 0] == pytest.approx(0.46)
    assert params['w_policy'][0, 0] == pytest.approx(theta + 0.1 / np.sqrt(0.47))


def test_sgd_step():
    params = {'w_value': np.array([[1.0], [2.0]])}
    SGD(ActorCriticConfig(optimizer='sgd', learning_rate=0.5), {}).step(
        params, {'w_value': np.array([[1.0], [-2.0]])})
    assert params['w_value'].tolist() == [[0.5], [3.0]]


def test_flat_form_has_a_fixed_order_and_round_trips():
    config = ActorCriticConfig(hidden_units=2, use_bias=True)
    shapes = parameter_shapes(config, 3, 2)
    assert list(shapes) == ['w_hidden', 'b_hidden', 'w_policy', 'b_policy', 'w_value',
                            'b_value']
    arrays = initial_parameters(config, 3, 2, np.random.default_rng(0))
    shuffled = dict(reversed(list(arrays.items())))      # dict order does not matter
    vector = flatten(shuffled)
    assert vector.shape == (6 + 2 + 4 + 2 + 2 + 1,)
    assert vector[:6].tolist() == arrays['w_hidden'].ravel().tolist()
    assert vector[-1] == arrays['b_value'][0]
    back = unflatten(vector, shapes)
    assert list(back) == list(shapes)
    assert all(np.array_equal(back[k], arrays[k]) for k in arrays)
    with pytest.raises(ValueError, match='have 16 values.*need 17'):
        unflatten(vector[:-1], shapes)


def test_initial_parameters_follow_init_scale():
    config = ActorCriticConfig(init_scale=0.0)
    params = initial_parameters(config, N_STATES, N_ACTIONS, np.random.default_rng(0))
    pi, values = policy_and_values(params, np.arange(N_STATES))
    assert np.allclose(pi, 1.0 / N_ACTIONS) and np.all(values == 0.0)


def test_config_rejects_inconsistent_values_by_name():
    with pytest.raises(ConfigError, match="'max_gradient_norm_accepted'"):
        ActorCriticConfig(max_grad_norm=10.0, max_gradient_norm_accepted=5.0)
    with pytest.raises(ConfigError, match="'optimizer'"):
        ActorCriticConfig(optimizer='adam')
    with pytest.raises(ConfigError, match="'n_steps'"):
        ActorCriticConfig(n_steps=0)


# --- observation vectors (inputs: vector): MLP policy and value ------------------------------------

OBS_SIZE = 4


def vector_batch(*columns) -> Transitions:
    return Transitions(*(np.asarray(column) for column in columns))


@pytest.mark.parametrize('activation', ['tanh', 'relu'])
def test_vector_network_gradient_matches_finite_differences(activation):
    config = ActorCriticConfig(inputs='vector', hidden_units=5, hidden_layers=2,
                               activation=activation)
    network = make_network(config, OBS_SIZE, N_ACTIONS)
    assert list(network.shapes) == ['policy.w0', 'policy.b0', 'policy.w1', 'policy.b1',
                                    'policy.w2', 'policy.b2', 'value.w0', 'value.b0',
                                    'value.w1', 'value.b1', 'value.w2', 'value.b2']
    rng = np.random.default_rng(3)
    params = {name: rng.normal(size=shape) for name, shape in network.shapes.items()}
    states = rng.normal(size=(6, OBS_SIZE))
    actions = np.array([2, 0, 1, 1, 2, 0])
    returns = rng.normal(size=6)
    advantages = returns - network.policy_and_values(params, states)[1]
    _, grads, _ = network.loss_and_gradients(params, states, actions, returns, 0.3, 0.7)
    assert list(grads) == list(network.shapes)
    h = 1e-6
    for name, array in params.items():
        for index in np.ndindex(array.shape):
            moved = {k: v.copy() for k, v in params.items()}
            moved[name][index] += h
            up = network.loss_and_gradients(moved, states, actions, returns, 0.3, 0.7,
                                            advantages)[0]
            moved[name][index] -= 2 * h
            down = network.loss_and_gradients(moved, states, actions, returns, 0.3, 0.7,
                                              advantages)[0]
            assert grads[name][index] == pytest.approx((up - down) / (2 * h), rel=1e-4,
                                                       abs=1e-7), (name, index)


def test_vector_flat_form_orders_by_network_layer_weight_first():
    config = ActorCriticConfig(inputs='vector', hidden_units=3)
    network = make_network(config, 2, 2)
    arrays = network.init(np.random.default_rng(0))
    vector = flatten(dict(reversed(list(arrays.items()))))
    assert vector.size == (2 * 3 + 3 + 3 * 2 + 2) + (2 * 3 + 3 + 3 + 1)
    assert vector[:6].tolist() == arrays['policy.w0'].ravel().tolist()
    assert vector[-1] == arrays['value.b1'][0]
    back = unflatten(vector, network.shapes)
    assert all(np.array_equal(back[k], arrays[k]) for k in arrays)
    with pytest.raises(ValueError, match="unknown parameter array 'critic.w0'"):
        flatten({'critic.w0': np.zeros(1)})


def test_vector_worker_gradient_over_a_truncated_and_a_terminated_segment():
    """Observation vectors through the worker: the same segments and bootstraps as the one-hot
    test above, the gradient the network's over the four transitions."""
    gamma = 0.9
    config = ActorCriticConfig(inputs='vector', hidden_units=4, discount=gamma, n_steps=5,
                               entropy_coef=0.2, value_coef=0.6, max_grad_norm=0.0)
    network = make_network(config, OBS_SIZE, N_ACTIONS)
    params = network.init(np.random.default_rng(1))
    obs = np.random.default_rng(2).normal(size=(6, OBS_SIZE))
    worker = ActorCriticWorker(config, OBS_SIZE, N_ACTIONS, seed=0, rows=(0, 1))
    worker.set_parameters(params, version=3)
    assert worker.act([0, 1], obs[:2]).shape == (2,)
    worker.learn(vector_batch([0, 1], obs[[0, 2]], [1, 2], [0.5, 0.0], obs[[1, 5]],
                             [False, False], [False, False]))
    worker.learn(vector_batch([0, 1], obs[[1, 5]], [0, 1], [0.0, 1.0], obs[[4, 3]],
                             [False, True], [True, False]))
    [gradient] = worker.take_gradients()
    v4 = network.policy_and_values(params, obs[[4]])[1][0]
    returns = np.array([0.5 + gamma * gamma * v4, gamma * v4, gamma * 1.0, 1.0])
    expected = network.loss_and_gradients(params, obs[[0, 1, 2, 5]], [1, 0, 2, 1], returns,
                                          0.2, 0.6)[1]
    for name in params:
        assert np.allclose(gradient.arrays[name], expected[name]), name
    assert worker.table().shape == (0, N_ACTIONS)


def test_vector_worker_refuses_observations_of_another_size_or_non_finite():
    config = ActorCriticConfig(inputs='vector', hidden_units=4)
    worker = ActorCriticWorker(config, OBS_SIZE, N_ACTIONS, seed=0, rows=(0,))
    worker.set_parameters(make_network(config, OBS_SIZE, N_ACTIONS).init(
        np.random.default_rng(0)), 0)
    with pytest.raises(ValueError, match=r'states need shape \(1, 4\)'):
        worker.act([0], np.zeros((1, 3)))
    bad = np.zeros((1, OBS_SIZE))
    bad[0, 2] = np.nan
    with pytest.raises(ValueError, match='next_states hold non-finite'):
        worker.learn(vector_batch([0], np.zeros((1, OBS_SIZE)), [0], [1.0], bad, [True],
                                 [False]))
    assert worker.pending() == {0: 0}
    with pytest.raises(ConfigError, match="'hidden_layers'"):
        ActorCriticConfig(hidden_layers=2)          # one-hot: one hidden layer at most
