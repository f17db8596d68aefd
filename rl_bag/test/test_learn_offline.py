"""Learning from a bag: transitions rebuilt from the recorded rows, offline Q-learning through the
agent's own update, fitted Q iteration, the checkpoint, and the command line. The bags hold real
in-process runs (the env and agent servers the nodes wrap), so "online" here is what the agent
really learned."""
from __future__ import annotations

import re
import subprocess
import sys

import numpy as np
import pytest

from bag_fixtures import LATCHED, SOURCE, STREAM, RunBag, description, float64_multi_array
from stream_fixtures import AGENT, online_q, recorded_run
from rl_agent_node import checkpoints
from rl_agent_node.algorithms import build_algorithm
from rl_agent_node.q_learning import QLearning, QLearningConfig
from rl_bag.learn_cli import agent_config, learn
from rl_bag.metadata import TopicInfo
from rl_bag.offline import empirical_model, fitted_q, learning_batches, replay
from rl_bag.reader import BagError
from rl_bag.recorded_stream import EVAL, TRAIN, UNKNOWN, read_stream
from rl_core.batches import Transitions


@pytest.fixture(scope='module')
def run_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp('learn') / 'run'
    agent = recorded_run(path, train=150, evaluations=30, republish_every=7)
    return path, agent


def test_rows_are_kept_once_and_republished_ones_counted(run_bag):
    path, agent = run_bag
    stream = read_stream(str(path))
    assert stream.namespace == '/lab' and stream.run_ids == [1]
    # Every 7th step went out twice: its state and reward rows, and the answer to them.
    assert stream.state.repeated > 0 and stream.reward.repeated > 0 \
        and stream.action.repeated > 0
    assert stream.state.conflicting == stream.reward.conflicting == \
        stream.action.conflicting == 0
    for rows in (stream.state, stream.reward, stream.action):
        assert len({tuple(k) for k in rows.keys.tolist()}) == len(rows)
    assert np.array_equal(stream.q_table, online_q(agent))
    assert np.count_nonzero(stream.q_table) > 10, 'the run reached the goal now and then'
    assert stream.model is not None and stream.model.n_states == 16


def test_one_pass_over_the_training_episodes_is_the_online_learning(run_bag):
    path, agent = run_bag
    stream = read_stream(str(path))
    data = stream.transitions()
    assert set(np.unique(data.modes)) <= {TRAIN, EVAL, UNKNOWN}
    train = data.select(data.modes == TRAIN)
    # One transition per training step, each learned once.
    assert len(train) == int(agent.core.algorithm.visits.sum())
    config, seed, source = agent_config(stream)
    assert config.learning_rate == AGENT['learning_rate'] and seed == AGENT['seed']
    assert 'agent_node' in source
    learner = QLearning(config, 16, 4, seed=seed)
    replay(learner, learning_batches(train.transitions, train.groups))
    assert np.array_equal(learner.q, online_q(agent))
    assert np.array_equal(learner.visits, agent.core.algorithm.visits)


@pytest.mark.parametrize('algorithm', ['double_q_learning', 'expected_sarsa'])
def test_the_recorded_learner_is_replayed_whichever_tabular_one_it_was(tmp_path, algorithm):
    agent = recorded_run(tmp_path / algorithm, train=60, evaluations=5,
                         agent={'algorithm': algorithm})
    stream = read_stream(str(tmp_path / algorithm))
    train = stream.transitions()
    train = train.select(train.modes == TRAIN)
    learner, _, how = learn(stream, 'replay', 10)
    assert type(learner) is type(agent.core.algorithm) and how.startswith(f'{algorithm}, 10')
    config, seed, _ = agent_config(stream)
    assert config == agent.core.algorithm.config
    once = build_algorithm(algorithm, config, stream.description, seed, 1)
    replay(once, learning_batches(train.transitions, train.groups))
    if algorithm == 'expected_sarsa':
        # Replayed once over the training episodes, it ends where the online agent did.
        assert np.array_equal(once.q, online_q(agent))
    else:
        # Double Q's coins come from the generator the agent also explores with, so a replay
        # (which does not act) draws other coins: the same entries learned, other values.
        assert np.array_equal(once.counts() > 0, agent.core.algorithm.counts() > 0)
        assert not np.array_equal(once.q, online_q(agent))
    fitted, _, _ = learn(stream, 'fitted_q', 1)
    assert type(fitted) is type(agent.core.algorithm)
    assert all(np.array_equal(t, fitted.q) for t in fitted.tables.values())


def test_batches_of_several_envs_replay_as_the_agent_learned_them(tmp_path):
    agent = recorded_run(tmp_path / 'run4', train=60, evaluations=8, num_envs=4,
                         agent={'learning_rate_schedule': 'visits'})
    stream = read_stream(str(tmp_path / 'run4'))
    data = stream.transitions()
    train = data.select(data.modes == TRAIN)
    batches = learning_batches(train.transitions, train.groups)
    assert max(len(b) for b in batches) > 1
    config, seed, _ = agent_config(stream)
    assert config.learning_rate_schedule == 'visits'
    learner = QLearning(config, 16, 4, seed=seed)
    replay(learner, batches)
    assert np.array_equal(learner.q, online_q(agent))


def test_more_passes_move_the_table_away_from_the_online_one(run_bag):
    stream = read_stream(str(run_bag[0]))
    one, _, _ = learn(stream, 'replay', 1)
    ten, data, how = learn(stream, 'replay', 10)
    assert '10 pass(es)' in how and len(data) > 1000
    # By default the step sizes follow the visits (the agent's own schedule with --schedule
    # recorded): they shrink from pass to pass, so the table settles.
    assert ten.config.learning_rate_schedule == 'visits' and 'step size max(0.01, 1/n^0.8)' \
        in how
    recorded, _, how = learn(stream, 'replay', 1, schedule='recorded')
    assert 'learning_rate 0.2 constant' in how
    assert not np.array_equal(one.q, ten.q) and not np.array_equal(one.q, recorded.q)
    assert ten.epsilon == AGENT['epsilon_min']


def _fitted_q_by_hand(t: Transitions, n_states, n_actions, discount, sweeps=20000):
    """Fitted Q iteration as written in the books: each sweep regresses every (s, a) on the
    mean of its samples' targets r + gamma max Q(s') (0 after terminated); untouched entries
    stay 0."""
    q = np.zeros((n_states, n_actions))
    for _ in range(sweeps):
        target = t.rewards + np.where(t.terminated, 0.0, discount * q.max(axis=1)[t.next_states])
        sums = np.zeros_like(q)
        counts = np.zeros_like(q)
        np.add.at(sums, (t.states, t.actions), target)
        np.add.at(counts, (t.states, t.actions), 1)
        new = np.divide(sums, counts, out=np.zeros_like(q), where=counts > 0)
        if np.max(np.abs(new - q)) < 1e-12:
            return new
        q = new
    return q


def test_fitted_q_is_fitted_q_iteration_on_the_table(run_bag):
    data = read_stream(str(run_bag[0])).transitions()
    q, converged = fitted_q(data.transitions, 16, 4, 0.95)
    assert converged
    assert np.allclose(q, _fitted_q_by_hand(data.transitions, 16, 4, 0.95), atol=1e-8)


def test_the_empirical_model_counts_and_sends_untaken_actions_nowhere():
    t = Transitions.of([0, 0, 0, 0], [0, 0, 0, 1], [1, 1, 1, 0], [0.0, 0.0, 1.0, 0.0],
                       [1, 1, 2, 2], [False, False, True, True])
    model = empirical_model(t, 3, 2)
    assert model.n_states == 4                         # the 3 states and "unknown"
    assert model.transition[0, 1, 1] == pytest.approx(2 / 3)
    assert model.transition[0, 1, 2] == pytest.approx(1 / 3)
    assert model.reward[0, 1, 2] == 1.0 and model.reward[0, 1, 1] == 0.0
    assert model.transition[0, 0, 3] == 1.0            # never taken
    assert list(model.terminal) == [False, False, True, True]
    q, _ = fitted_q(t, 3, 2, 0.9)
    assert q[0, 1] == pytest.approx(1 / 3 + 2 / 3 * 0.9 * q[1].max())
    assert q[0, 0] == 0.0 and q[1, 0] == 0.0           # 1 -> 2 is terminal without reward


def test_the_command_line_writes_an_agent_checkpoint_and_compares_the_values(run_bag,
                                                                             tmp_path):
    path, agent = run_bag
    out = tmp_path / 'agent.npz'
    proc = subprocess.run([sys.executable, '-m', 'rl_bag.learn_cli', str(path), '--out',
                           str(out), '--method', 'fitted_q'], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    text = proc.stdout
    assert 'fitted_q: value iteration on the empirical model' in text
    assert "env model: the bag's model topic" in text
    offline = float(re.search(r'offline \(fitted_q\) +([0-9.]+)', text).group(1))
    online = float(re.search(r"online \(the bag's last q_table\) +([0-9.]+)", text).group(1))
    assert 0.0 <= online <= 1.0 and 0.0 <= offline <= 0.744
    state, values = checkpoints.load(str(out))
    assert state.algorithm == 'q_learning' and state.train_episodes_done == 0
    assert state.extra['method'] == 'fitted_q' and state.extra['transitions'] > 1000
    # The agent's own algorithm takes the state back.
    learner = QLearning(QLearningConfig(), 16, 4)
    learner.load_state_dict(values)
    assert learner.q.shape == (16, 4) and learner.epsilon == AGENT['epsilon_min']
    assert learner.visits.sum() == state.extra['transitions']


def test_a_bag_of_contract_version_1_is_refused_in_one_sentence(tmp_path):
    bag = RunBag(tmp_path / 'v1')
    # A description of contract 1, as the bags recorded before contract 2 have.
    bag.writer.add_topic(TopicInfo('/lab/description', 'std_msgs/msg/String', 'cdr', [LATCHED],
                                   SOURCE.type_hash('std_msgs/msg/String')),
                         SOURCE.get('std_msgs/msg/String'))
    bag.writer.add_topic(TopicInfo('/lab/state', 'std_msgs/msg/Float64MultiArray', 'cdr',
                                   [STREAM], SOURCE.type_hash('std_msgs/msg/Float64MultiArray')),
                         SOURCE.get('std_msgs/msg/Float64MultiArray'))
    bag.writer.write('/lab/description', description(), 1, 1, 1)
    bag.writer.write('/lab/state', float64_multi_array(   # a v1 state: no header
        [[0, 0, 0, 0]], 'env', 'env_index,episode_id,step_id,observation'), 2, 2, 1)
    bag.close()
    with pytest.raises(BagError, match='contract version 1.*this build reads versions 2 and 3'):
        read_stream(str(tmp_path / 'v1'))
    proc = subprocess.run([sys.executable, '-m', 'rl_bag.learn_cli', str(tmp_path / 'v1')],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1 and 'contract version 1' in proc.stderr
    assert 'Traceback' not in proc.stderr
