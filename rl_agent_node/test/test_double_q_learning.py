"""Double Q-learning: updates computed by hand, the coin, batches, persistence."""
import numpy as np
import pytest

from rl_agent_node import checkpoints
from rl_agent_node.algorithms import ALGORITHMS, build_algorithm
from rl_agent_node.double_q_learning import DoubleQLearning, DoubleQLearningConfig
from rl_core.batches import Transitions


class Coins:
    """Stands in for the learner's generator in ``learn``: scripted uniforms (< 0.5 is
    heads: update A), and a record of how many were drawn."""

    def __init__(self, *values):
        self.values, self.drawn = list(values), 0

    def random(self, n):
        self.drawn += n
        out, self.values = self.values[:n], self.values[n:]
        return np.array(out)


def make(seed=0, **kw):
    kw.setdefault('discount', 0.5)
    kw.setdefault('learning_rate', 0.5)
    agent = DoubleQLearning(DoubleQLearningConfig(**kw), 3, 2, np.random.default_rng(seed))
    agent.tables['a'][1] = [1.0, 3.0]
    agent.tables['b'][1] = [5.0, 2.0]
    return agent


def step(agent, coin, s=0, a=0, r=1.0, s2=1, terminated=False):
    agent.rng = Coins(coin)
    return agent.learn(Transitions.of(0, s, a, r, s2, terminated))


def test_heads_updates_a_with_bs_value_of_as_greedy_action():
    agent = make()
    y = step(agent, 0.2)
    # a* = argmax A(1, .) = 1; target 1 + 0.5 B(1, 1) = 2 (Q-learning on A: 1 + 0.5 x 3)
    assert y.tolist() == [2.0]
    assert agent.tables['a'][0, 0] == 1.0          # 0 + 0.5 (2 - 0)
    assert agent.tables['b'][0, 0] == 0.0


def test_tails_updates_b_with_as_value_of_bs_greedy_action():
    agent = make()
    y = step(agent, 0.7)
    # b* = argmax B(1, .) = 0; target 1 + 0.5 A(1, 0) = 1.5
    assert y.tolist() == [1.5]
    assert agent.tables['b'][0, 0] == 0.75 and agent.tables['a'][0, 0] == 0.0


def test_tied_greedy_actions_share_the_other_tables_value():
    agent = make()
    agent.tables['a'][1] = [3.0, 3.0]
    # B's values of both maximal actions of A, averaged: 1 + 0.5 (5 + 2) / 2
    assert step(agent, 0.1).tolist() == [2.75]


def test_terminated_does_not_bootstrap():
    agent = make()
    assert step(agent, 0.1, terminated=True).tolist() == [1.0]
    assert step(agent, 0.9, terminated=True).tolist() == [1.0]


def test_acts_on_the_sum_and_publishes_the_mean():
    agent = make(epsilon=0.0)
    # A(1) = [1, 3], B(1) = [5, 2]: sum [6, 5] -> action 0 (A alone would say 1)
    assert agent.act(np.zeros(1, np.int64), np.array([1]), explore=False).tolist() == [0]
    assert agent.table()[1].tolist() == [3.0, 2.5]
    assert np.array_equal(agent.greedy_policy(), agent.table().argmax(axis=1))


def test_a_batch_takes_targets_before_it_and_counts_visits_per_table():
    agent = make(learning_rate_schedule='visits', learning_rate_exponent=1.0,
                 learning_rate_min=0.0)
    # rows 0 and 2 update A(0, 0) (heads), row 1 B(1, 1) and row 3 B(0, 0) (tails)
    agent.rng = Coins(0.1, 0.9, 0.3, 0.6)
    batch = Transitions.of([0, 1, 2, 3], [0, 1, 0, 0], [0, 1, 0, 0], [0.0, 0.0, 1.0, 1.0],
                           [1, 2, 1, 1], [False, True, False, False])
    y = agent.learn(batch)
    # heads: 0 + 0.5 B(1, 1) = 1 and 1 + 1 = 2; tails: 0 (terminal), 1 + 0.5 A(1, 0) = 1.5
    assert y.tolist() == [1.0, 0.0, 2.0, 1.5]
    # A(0, 0): alpha 1 -> 1, alpha 1/2 -> 1.5; B(1, 1): alpha 1 -> 0; B(0, 0): alpha 1 -> 1.5
    assert agent.tables['a'][0, 0] == pytest.approx(1.5)
    assert agent.tables['b'][1, 1] == 0.0 and agent.tables['b'][0, 0] == 1.5
    assert agent.table_visits['a'][0, 0] == 2 and agent.table_visits['b'][0, 0] == 1
    assert agent.counts()[0, 0] == 3 and agent.counts()[1, 1] == 1
    # A's next update of (0, 0) is its third (alpha 1/3) though B's was its first
    step(agent, 0.2, r=0.0, s2=2, terminated=True)
    assert agent.tables['a'][0, 0] == pytest.approx(1.5 - 1.5 / 3)


def test_one_coin_per_row_whatever_the_batch_holds():
    """The stream a batch consumes depends on its size only (reproducible batches)."""
    agent = make()
    agent.rng = coins = Coins(*([0.4] * 5))
    agent.learn(Transitions.of(np.arange(5), 0, 0, 0.0, 1, [True, False, True, False, True]))
    assert coins.drawn == 5
    real = make(seed=3)
    before = np.random.default_rng(3)
    real.learn(Transitions.of(np.arange(7), 0, 1, 1.0, 2, False))
    before.random(7)
    assert real.rng.random() == before.random()


def test_the_coin_is_fair():
    agent = make(seed=1, learning_rate=1.0)
    agent.learn(Transitions.of(np.arange(4000), np.arange(4000) % 3, 0, 1.0, 0, True))
    share_a = agent.table_visits['a'].sum() / 4000
    assert abs(share_a - 0.5) < 0.03


def feed(steps, seed=11):
    """Batches of 4 rows: (states, rewards, next states, terminated)."""
    rng = np.random.default_rng(seed)
    return [(rng.integers(0, 3, 4), rng.random(4), rng.integers(0, 3, 4), rng.random(4) < 0.2)
            for _ in range(steps)]


def drive(agent, inputs):
    rows = np.arange(4)
    for s, r, s2, done in inputs:
        agent.learn(Transitions.of(rows, s, agent.act(rows, s, True), r, s2, done))
        agent.end_episodes(rows[done])


def test_state_round_trip_resumes_exactly(tmp_path):
    config = dict(learning_rate_schedule='visits', epsilon_decay=0.9)
    inputs = feed(40)
    straight, first = make(seed=2, **config), make(seed=2, **config)
    drive(straight, inputs)
    drive(first, inputs[:20])
    path = str(tmp_path / 'dq.npz')
    checkpoints.save(path, checkpoints.AgentState(first.kind), first)
    resumed = make(seed=99, **config)
    resumed.load_state_dict(checkpoints.load(path)[1])
    assert np.array_equal(resumed.table_visits['b'], first.table_visits['b'])
    drive(resumed, inputs[20:])
    for name in ('a', 'b'):
        assert np.array_equal(resumed.tables[name], straight.tables[name])
        assert np.array_equal(resumed.table_visits[name], straight.table_visits[name])
    assert resumed.epsilon == straight.epsilon


def test_load_refuses_a_state_without_per_table_visits():
    agent = make()
    state = agent.state_dict()
    del state['visits_b']
    with pytest.raises(ValueError, match="table 'b'"):
        make().load_state_dict(state)


def test_registered_for_the_agent_node():
    entry = ALGORITHMS['double_q_learning']
    assert entry.config_cls is DoubleQLearningConfig and not entry.needs_model
    description = {'env_id': 'FrozenLake-v1', 'observation_space': {'type': 'Discrete', 'n': 16},
                   'action_space': {'type': 'Discrete', 'n': 4}}
    algo = build_algorithm('double_q_learning', DoubleQLearningConfig(), description, 5, 4)
    assert isinstance(algo, DoubleQLearning) and algo.table().shape == (16, 4)
