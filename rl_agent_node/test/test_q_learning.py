import numpy as np
import pytest

from rl_agent_node import checkpoints
from rl_agent_node.q_learning import QLearning, QLearningConfig, argmax_random_tie
from rl_core import checkpoint
from rl_core.config import ConfigError

from one_row import act_one, end_one_episode, learn_one


def make(seed=0, **kw):
    return QLearning(QLearningConfig(**kw), 3, 2,
                     np.random.default_rng(seed))


def test_update_by_hand_bootstraps_from_next_state():
    agent = make(learning_rate=0.5, discount=0.9, initial_value=0.0)
    agent.q[1] = [2.0, 4.0]
    td = learn_one(agent, 0, 1, 1.0, 1, False)
    # target = 1 + 0.9 * max(2, 4) = 4.6; Q = 0.5 * 0 + 0.5 * 4.6
    assert td == pytest.approx(4.6)
    assert agent.q[0, 1] == pytest.approx(2.3)
    # A second update moves halfway again: 2.3 + 0.5 * (4.6 - 2.3)
    learn_one(agent, 0, 1, 1.0, 1, False)
    assert agent.q[0, 1] == pytest.approx(3.45)


def test_terminated_step_does_not_bootstrap_but_truncated_does():
    agent = make(learning_rate=1.0, discount=0.5)
    agent.q[2] = [10.0, 8.0]
    learn_one(agent, 0, 0, 1.0, 2, True)
    assert agent.q[0, 0] == pytest.approx(1.0)
    # Truncation (time limit) is not an end of the MDP: the value of s' still counts.
    learn_one(agent, 1, 0, 1.0, 2, False)
    assert agent.q[1, 0] == pytest.approx(1.0 + 0.5 * 10.0)


def test_initial_value_beta_fills_the_table():
    assert np.all(make(initial_value=0.75).q == 0.75)


def test_ties_are_broken_at_random_and_reproducibly():
    values = np.array([1.0, 3.0, 3.0, 0.0, 3.0])
    picks = [argmax_random_tie(values, np.random.default_rng(7)) for _ in range(1)]
    rng_a, rng_b = np.random.default_rng(7), np.random.default_rng(7)
    seq_a = [argmax_random_tie(values, rng_a) for _ in range(200)]
    seq_b = [argmax_random_tie(values, rng_b) for _ in range(200)]
    assert seq_a == seq_b                       # same seed, same choices
    assert set(seq_a) == {1, 2, 4}              # every maximum is chosen, nothing else
    assert picks[0] in (1, 2, 4)
    assert argmax_random_tie(np.array([0.0, 5.0, 1.0]), rng_a) == 1  # no tie: the maximum


def test_epsilon_greedy_explores_at_rate_epsilon_and_decays():
    agent = make(epsilon=0.5, epsilon_decay=0.5, epsilon_min=0.1)
    agent.q[0] = [0.0, 1.0]
    picks = np.array([act_one(agent, 0) for _ in range(4000)])
    # greedy action 1 with prob 1 - eps/2 = 0.75
    assert abs(np.mean(picks == 1) - 0.75) < 0.03
    assert act_one(agent, 0, explore=False) == 1
    end_one_episode(agent)
    assert agent.epsilon == pytest.approx(0.25)
    for _ in range(10):
        end_one_episode(agent)
    assert agent.epsilon == pytest.approx(0.1)


def test_two_seeded_runs_match():
    a, b = make(seed=3, epsilon=0.3), make(seed=3, epsilon=0.3)
    for agent in (a, b):
        for t in range(500):
            s = t % 3
            act = act_one(agent, s)
            learn_one(agent, s, act, float(act == 1), (s + 1) % 3, t % 7 == 0)
    assert np.array_equal(a.q, b.q)


def test_save_and_load_round_trip_without_pickle(tmp_path):
    agent = make(epsilon=0.4)
    agent.q[:] = np.arange(6).reshape(3, 2)
    end_one_episode(agent)
    path = str(tmp_path / 'q.npz')
    checkpoints.save(path, checkpoints.AgentState(agent.kind), agent)
    other = make()
    other.load_state_dict(checkpoints.load(path)[1])
    assert np.array_equal(other.q, agent.q)
    assert other.epsilon == agent.epsilon and other.episodes == 1
    with np.load(path, allow_pickle=False) as data:
        assert int(data['format_version']) == checkpoint.FORMAT_VERSION


def test_load_refuses_a_table_of_another_shape(tmp_path):
    path = str(tmp_path / 'q.npz')
    checkpoints.save(path, checkpoints.AgentState('q_learning'), make())
    wrong = QLearning(QLearningConfig(), 4, 2, np.random.default_rng(0))
    with pytest.raises(ValueError, match='shape'):
        wrong.load_state_dict(checkpoints.load(path)[1])


@pytest.mark.parametrize('field,value', [('learning_rate', -0.1), ('learning_rate', 0.0),
                                         ('discount', 1.5), ('epsilon', -0.01),
                                         ('epsilon_decay', 0.0)])
def test_invalid_config_names_the_parameter(field, value):
    with pytest.raises(ConfigError) as err:
        QLearningConfig(**{field: value})
    assert err.value.name == field and field in str(err.value)
