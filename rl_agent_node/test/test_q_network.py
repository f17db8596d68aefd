"""The Q-network: exact gradients, the survey's special case, replay/target switches, saving."""
import numpy as np
import pytest

from rl_agent_node import checkpoints
from rl_agent_node.q_learning import QLearning, QLearningConfig
from rl_agent_node.q_network import QNetwork, QNetworkConfig
from rl_core import checkpoint
from rl_core.config import ConfigError

from one_row import end_one_episode, learn_one


def numeric_gradient(net, states, actions, targets, name, h=1e-6):
    grad = np.zeros_like(net.params[name])
    for index in np.ndindex(grad.shape):
        params = {k: v.copy() for k, v in net.params.items()}
        params[name][index] += h
        up = net.loss_and_gradients(states, actions, targets, params)[0]
        params[name][index] -= 2 * h
        down = net.loss_and_gradients(states, actions, targets, params)[0]
        grad[index] = (up - down) / (2 * h)
    return grad


@pytest.mark.parametrize('hidden_units, use_bias', [(0, False), (0, True), (5, False), (5, True)])
def test_analytic_gradient_matches_finite_differences(hidden_units, use_bias):
    net = QNetwork(QNetworkConfig(hidden_units=hidden_units, use_bias=use_bias, init_scale=1.0),
                   6, 3, np.random.default_rng(4))
    rng = np.random.default_rng(5)
    for name in net.params:          # random biases too, so every gradient term is exercised
        net.params[name] = rng.normal(size=net.params[name].shape)
    states = np.array([0, 3, 3, 5, 1])   # a repeated state exercises the row accumulation
    actions = np.array([2, 0, 1, 1, 2])
    targets = rng.normal(size=5)
    _, grads = net.loss_and_gradients(states, actions, targets)
    assert set(grads) == set(net.params)
    for name, grad in grads.items():
        assert np.allclose(grad, numeric_gradient(net, states, actions, targets, name),
                           atol=1e-7, rtol=1e-5), name


def test_the_survey_network_is_a_q_table_with_twice_the_step():
    """No hidden layer, no bias: each SGD step of size eta is a Q-learning step alpha = 2 eta."""
    eta = 0.05
    net = QNetwork(QNetworkConfig(learning_rate=eta, discount=0.9, init_scale=0.0,
                                  epsilon=0.0), 5, 2, np.random.default_rng(0))
    table = QLearning(QLearningConfig(learning_rate=2 * eta, discount=0.9, epsilon=0.0),
                      5, 2, np.random.default_rng(0))
    rng = np.random.default_rng(1)
    for _ in range(200):
        s, a, s2 = int(rng.integers(5)), int(rng.integers(2)), int(rng.integers(5))
        r, done = float(rng.normal()), bool(rng.random() < 0.2)
        td_table = learn_one(table, s, a, r, s2, done)
        assert learn_one(net, s, a, r, s2, done) == pytest.approx(td_table)
    assert np.allclose(net.q, table.q)


def test_target_network_is_held_until_copied():
    net = QNetwork(QNetworkConfig(target_update_every=3, learning_rate=0.5), 4, 2,
                   np.random.default_rng(0))
    frozen = net.target['w_out'].copy()
    learn_one(net, 0, 1, 1.0, 1, False)
    learn_one(net, 1, 0, 1.0, 2, False)
    assert np.array_equal(net.target['w_out'], frozen)
    assert not np.array_equal(net.params['w_out'], frozen)
    learn_one(net, 2, 0, 1.0, 3, True)
    assert np.array_equal(net.target['w_out'], net.params['w_out'])


def test_replay_learns_only_once_a_batch_is_stored_and_samples_with_the_seed():
    def run(seed):
        net = QNetwork(QNetworkConfig(replay_capacity=10, batch_size=4, learning_rate=0.5),
                       4, 2, np.random.default_rng(seed))
        start = net.params['w_out'].copy()
        for i in range(3):
            learn_one(net, i, 0, 1.0, i + 1, False)
        assert np.array_equal(net.params['w_out'], start) and net.updates == 0
        for i in range(20):
            learn_one(net, i % 4, i % 2, float(i % 3 == 0), (i + 1) % 4, i % 5 == 0)
        assert net.updates == 20 and net.replay_size == 10
        return net.q
    assert np.array_equal(run(7), run(7))
    assert not np.array_equal(run(7), run(8))


def test_one_seed_reproduces_init_and_exploration():
    def run(seed):
        net = QNetwork(QNetworkConfig(hidden_units=4, epsilon=0.5), 6, 4,
                       np.random.default_rng(seed))
        actions = net.act(np.zeros(50, np.int64), np.arange(50) % 6)
        return net.params['w_hidden'].copy(), actions.tolist()
    (w1, a1), (w2, a2), (w3, _) = run(3), run(3), run(4)
    assert np.array_equal(w1, w2) and a1 == a2 and not np.array_equal(w1, w3)


def test_save_and_load_without_pickle(tmp_path):
    config = QNetworkConfig(hidden_units=3, use_bias=True, target_update_every=5)
    net = QNetwork(config, 5, 2, np.random.default_rng(0))
    for i in range(12):
        learn_one(net, i % 5, i % 2, 1.0, (i + 2) % 5, i % 4 == 0)
    end_one_episode(net)
    path = str(tmp_path / 'net.npz')
    checkpoints.save(path, checkpoints.AgentState(net.kind), net)
    with np.load(path, allow_pickle=False) as data:
        assert int(data['format_version']) == checkpoint.FORMAT_VERSION
    other = QNetwork(config, 5, 2, np.random.default_rng(99))
    other.load_state_dict(checkpoints.load(path)[1])
    assert np.array_equal(other.q, net.q) and other.epsilon == net.epsilon
    assert other.updates == net.updates and other.episodes == 1
    linear = QNetwork(QNetworkConfig(), 5, 2, np.random.default_rng(0))
    with pytest.raises(ValueError, match='layers'):
        linear.load_state_dict(checkpoints.load(path)[1])


@pytest.mark.parametrize('name, value', [('learning_rate', 0.0), ('discount', 1.5),
                                         ('hidden_units', -1), ('batch_size', 0)])
def test_bad_parameters_name_themselves(name, value):
    with pytest.raises(ConfigError) as err:
        QNetworkConfig(**{name: value})
    assert err.value.name == name
