"""Expected SARSA: targets computed by hand from the epsilon-greedy policy."""
import numpy as np
import pytest

from rl_agent_node.algorithms import ALGORITHMS
from rl_agent_node.expected_sarsa import ExpectedSarsa, ExpectedSarsaConfig
from rl_agent_node.q_learning import QLearning, QLearningConfig
from rl_core.batches import Transitions

from one_row import end_one_episode, learn_one


def make(n_actions=2, **kw):
    kw.setdefault('discount', 0.5)
    kw.setdefault('learning_rate', 0.5)
    return ExpectedSarsa(ExpectedSarsaConfig(**kw), 3, n_actions, np.random.default_rng(0))


def test_target_averages_over_the_epsilon_greedy_policy():
    agent = make(epsilon=0.5)
    agent.q[1] = [1.0, 3.0]
    td = learn_one(agent, 0, 0, 1.0, 1, False)
    # pi(. | 1) = [0.25, 0.75]: expected 0.25 + 2.25 = 2.5; target 1 + 0.5 x 2.5 = 2.25
    assert td == pytest.approx(2.25)
    assert agent.q[0, 0] == pytest.approx(1.125)


def test_tied_maximal_actions_share_the_greedy_share():
    agent = make(n_actions=3, epsilon=0.3)
    agent.q[1] = [3.0, 3.0, 1.0]
    learn_one(agent, 0, 0, 0.0, 1, False)
    # pi = 0.1 + 0.7 [1/2, 1/2, 0] = [0.45, 0.45, 0.1]: expected 2.7 + 0.1 = 2.8
    assert agent.q[0, 0] == pytest.approx(0.5 * 0.5 * 2.8)


def test_uses_the_current_epsilon():
    agent = make(epsilon=1.0, epsilon_decay=0.5)
    agent.q[1] = [0.0, 4.0]
    learn_one(agent, 0, 0, 0.0, 1, False)              # epsilon 1: the mean, 2
    assert agent.q[0, 0] == pytest.approx(0.5 * 0.5 * 2.0)
    end_one_episode(agent)  # epsilon 0.5: 0.25 x 0 + 0.75 x 4 = 3
    learn_one(agent, 0, 1, 0.0, 1, False)
    assert agent.q[0, 1] == pytest.approx(0.5 * 0.5 * 3.0)


def test_greedy_policy_gives_q_learnings_target_and_terminated_no_bootstrap():
    sarsa, q = make(epsilon=0.0), QLearning(QLearningConfig(discount=0.5, learning_rate=0.5,
                                                            epsilon=0.0), 3, 2,
                                            np.random.default_rng(0))
    for agent in (sarsa, q):
        agent.q[1] = [2.0, 4.0]
        learn_one(agent, 0, 0, 1.0, 1, False)
        learn_one(agent, 2, 1, 1.0, 1, True)
    assert np.array_equal(sarsa.q, q.q)
    assert sarsa.q[2, 1] == 0.5


def test_a_batch_takes_targets_before_it():
    agent = make(epsilon=0.0)
    agent.q[1] = [2.0, 4.0]
    batch = Transitions.of([0, 1, 2], [0, 1, 0], [0, 1, 0], [0.0, 0.0, 1.0], [1, 2, 1],
                           [False, True, False])
    assert agent.learn(batch).tolist() == [2.0, 0.0, 3.0]
    # 0 -> 1 -> 1 + 0.5 (3 - 1) = 2; Q(1, 1) = 4 + 0.5 (0 - 4)
    assert agent.q[0, 0] == 2.0 and agent.q[1, 1] == 2.0


def test_registered_for_the_agent_node():
    entry = ALGORITHMS['expected_sarsa']
    assert entry.config_cls is ExpectedSarsaConfig and not entry.per_row
