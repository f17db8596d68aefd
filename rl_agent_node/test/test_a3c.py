"""The A3C roles: a worker's segments and gradients, the learner's checks, staleness, saving."""
import os

import numpy as np
import pytest

from rl_agent_node.a3c import (ActorCriticLearner, ActorCriticWorker, Gradient, GradientRejected,
                               staleness_buckets)
from rl_agent_node.actor_critic import ActorCriticConfig, flatten, unflatten
from rl_agent_node.q_network import QNetwork, QNetworkConfig
from rl_core.batches import Transitions
from rl_core import checkpoint
from rl_core.checkpoint import CheckpointError

N_STATES, N_ACTIONS = 5, 3


def learner_and_worker(config=None, rows=(0, 1)):
    config = config or ActorCriticConfig(init_scale=1.0)
    learner = ActorCriticLearner(config, N_STATES, N_ACTIONS, seed=1)
    worker = ActorCriticWorker(config, N_STATES, N_ACTIONS, seed=2, rows=rows)
    worker.set_parameters(*learner.parameters())
    return learner, worker


def one_gradient(worker, row=0, state=0):
    worker.learn(Transitions.of(row, state, 1, 1.0, 2, True))
    [gradient] = worker.take_gradients()
    return gradient


# --- the worker ---------------------------------------------------------------------------------

def test_worker_samples_from_pi_with_its_seed_and_acts_greedily_without_exploring():
    learner, worker = learner_and_worker(ActorCriticConfig(init_scale=2.0), rows=range(4))
    pi = worker.snapshot()
    assert np.allclose(pi, learner.policy()) and np.allclose(pi.sum(axis=1), 1.0)
    draws = np.concatenate([worker.act([0, 1, 2, 3], [3, 3, 3, 3]) for _ in range(5000)])
    frequencies = np.bincount(draws, minlength=N_ACTIONS) / draws.size
    assert np.allclose(frequencies, pi[3], atol=0.02)
    twin = ActorCriticWorker(worker.config, N_STATES, N_ACTIONS, seed=2, rows=range(4))
    twin.set_parameters(*learner.parameters())
    again = np.concatenate([twin.act([0, 1, 2, 3], [3, 3, 3, 3]) for _ in range(5000)])
    assert np.array_equal(draws, again)
    assert worker.act([0, 1], [3, 4], explore=False).tolist() == pi[[3, 4]].argmax(1).tolist()


def test_greedy_ties_go_to_the_first_action():
    _, worker = learner_and_worker(ActorCriticConfig(init_scale=0.0))
    assert worker.act([0, 1], [2, 3], explore=False).tolist() == [0, 0]
    assert worker.epsilon is None


def test_worker_needs_parameters_and_takes_only_newer_ones():
    learner, _ = learner_and_worker()
    worker = ActorCriticWorker(learner.config, N_STATES, N_ACTIONS, seed=0, rows=(0,))
    with pytest.raises(RuntimeError, match='no parameters yet'):
        worker.act([0], [0])
    arrays, version = learner.parameters()
    assert worker.set_parameters(arrays, version)
    older = {k: v + 1.0 for k, v in arrays.items()}
    assert not worker.set_parameters(older, version)
    assert np.array_equal(worker.params['w_policy'], arrays['w_policy'])
    assert worker.set_parameters(older, 0, force=True) and worker.version == 0
    with pytest.raises(ValueError, match='w_policy has shape'):
        worker.set_parameters(dict(arrays, w_policy=np.zeros((2, 2))), version + 1)


def test_a_segment_completes_after_n_steps_or_at_the_end_of_its_episode():
    _, worker = learner_and_worker(ActorCriticConfig(n_steps=3), rows=(0, 1, 2))
    # Row 0 runs on, row 1 terminates at its second step, row 2 is truncated at its first.
    worker.learn(Transitions.of([0, 1, 2], [0, 0, 0], 0, 0.0, [1, 1, 1], False,
                                [False, False, True]))
    assert worker.pending() == {0: 1, 1: 1, 2: 0}
    assert [g.transitions for g in worker.take_gradients()] == [1]
    worker.learn(Transitions.of([0, 1], [1, 1], 0, 0.0, [2, 4], [False, True]))
    assert worker.pending() == {0: 2, 1: 0, 2: 0}
    worker.learn(Transitions.of([0], [2], 0, 0.0, [3], False))
    assert worker.pending() == {0: 0, 1: 0, 2: 0}
    # One gradient per learn call, over every segment it completed.
    assert [g.transitions for g in worker.take_gradients()] == [2, 3]
    assert worker.take_gradients() == [] and worker.transitions == 6


def test_a_bad_batch_is_refused_whole():
    _, worker = learner_and_worker()
    worker.learn(Transitions.of(0, 0, 0, 0.0, 1, False))
    for batch, message in (
            (Transitions.of([0, 5], 0, 0, 0.0, 1, False), r'rows \[5\] are not'),
            (Transitions.of([0, 1], [0, 9], 0, 0.0, 1, False), 'states must lie in'),
            (Transitions.of([0, 1], 0, [0, 3], 0.0, 1, False), 'actions must lie in'),
            (Transitions.of([0, 1], 0, 0, [0.0, np.nan], 1, False), 'non-finite')):
        with pytest.raises(ValueError, match=message):
            worker.learn(batch)
    assert worker.pending() == {0: 1, 1: 0} and worker.take_gradients() == []


# --- the learner --------------------------------------------------------------------------------

def test_learner_applies_a_gradient_and_versions_its_parameters():
    learner, worker = learner_and_worker(ActorCriticConfig(optimizer='sgd', learning_rate=0.5))
    before, version = learner.parameters()
    gradient = one_gradient(worker)
    assert learner.apply(gradient) == 0
    after, new_version = learner.parameters()
    assert new_version == version + 1
    for name in before:
        assert np.allclose(after[name], before[name] - 0.5 * gradient.arrays[name])


def test_learner_rejects_malformed_gradients_with_reasons():
    learner, worker = learner_and_worker(ActorCriticConfig(max_gradient_norm_accepted=10.0))
    good = one_gradient(worker)
    bad = {
        'type': ({'w_policy': 0}, 'expected a Gradient'),
        'shape': (Gradient(0, dict(good.arrays, w_policy=np.zeros((5, 2))), 1),
                  r'w_policy has shape \(5, 2\), the network needs \(5, 3\)'),
        'missing': (Gradient(0, {'w_policy': good.arrays['w_policy']}, 1),
                    r"arrays \['w_policy'\], the network has"),
        'non-finite': (Gradient(0, dict(good.arrays, w_value=np.full((5, 1), np.nan)), 1),
                       'w_value holds non-finite values'),
        'norm': (Gradient(0, {'w_policy': np.zeros((5, 3)), 'w_value': np.full((5, 1), 100.0)},
                          1),
                 'global norm 223.607 above max_gradient_norm_accepted 10'),
        'future': (Gradient(4, good.arrays, 1), "outside the learner's versions 0..0"),
        'empty': (Gradient(0, good.arrays, 0), 'not a positive integer'),
    }
    for name, (gradient, reason) in bad.items():
        assert learner.check(gradient) is not None, name
        with pytest.raises(GradientRejected, match=reason):
            learner.apply(gradient)
    assert learner.version == 0
    assert learner.rejected == {'type': 1, 'shape': 2, 'non-finite': 1, 'norm': 1,
                                'version': 1, 'transitions': 1}
    assert learner.check(good) is None and learner.apply(good) == 0


def test_learner_counts_staleness_and_can_refuse_old_gradients():
    config = ActorCriticConfig(max_staleness=2)
    learner, worker = learner_and_worker(config)
    old = [one_gradient(worker) for _ in range(4)]             # all against version 0
    assert [learner.apply(g) for g in old[:3]] == [0, 1, 2]
    with pytest.raises(GradientRejected, match='3 versions behind the learner'):
        learner.apply(old[3])
    worker.set_parameters(*learner.parameters())
    assert learner.apply(one_gradient(worker)) == 0
    assert learner.staleness() == {'count': 4, 'mean': 0.75, 'max': 2,
                                   'histogram': {0: 2, 1: 1, 2: 1}}
    assert learner.rejected == {'stale': 1}


def test_staleness_buckets_count_each_lag_once():
    """Lags 5 and 7 never occurred: 9 and 12 must not take their places beside the >=8
    bucket that holds them."""
    histogram = {0: 10, 1: 4, 2: 3, 3: 2, 4: 1, 6: 1, 9: 2, 12: 5}
    buckets = staleness_buckets(histogram)
    assert buckets == {'0': 10, '1': 4, '2': 3, '3': 2, '4': 1, '6': 1, '>=8': 7}
    assert sum(buckets.values()) == sum(histogram.values())
    assert staleness_buckets({0: 3, 8: 1}) == {'0': 3, '>=8': 1}
    assert staleness_buckets({}) == {}


def test_a_gradient_survives_the_flat_wire_form():
    learner, worker = learner_and_worker(ActorCriticConfig(hidden_units=3, use_bias=True))
    gradient = one_gradient(worker)
    wire = Gradient(gradient.version, unflatten(flatten(gradient.arrays), learner.shapes),
                    gradient.transitions)
    twin = ActorCriticLearner(learner.config, N_STATES, N_ACTIONS, seed=1)
    learner.apply(gradient)
    twin.apply(wire)
    assert np.array_equal(flatten(learner.params), flatten(twin.params))


# --- saving -------------------------------------------------------------------------------------

def test_save_and_load_round_trip(tmp_path):
    learner, worker = learner_and_worker()
    for _ in range(3):
        learner.apply(one_gradient(worker))
    path = str(tmp_path / 'learner.npz')
    learner.save(path)
    assert os.listdir(tmp_path) == ['learner.npz']         # no temporary file left behind
    loaded = ActorCriticLearner(learner.config, N_STATES, N_ACTIONS, seed=99)
    loaded.load(path)
    assert loaded.version == 3 and loaded.staleness() == learner.staleness()
    assert loaded.transitions == learner.transitions == 3
    assert np.array_equal(flatten(loaded.params), flatten(learner.params))
    # The RMSProp statistics came back too: the next step is the same.
    gradient = one_gradient(worker)
    learner.apply(gradient)
    loaded.apply(gradient)
    assert np.array_equal(flatten(loaded.params), flatten(learner.params))


def test_load_refuses_files_that_do_not_fit(tmp_path):
    learner, _ = learner_and_worker()
    foreign = str(tmp_path / 'q_network.npz')
    checkpoint.save(foreign, 'q_network', QNetwork(QNetworkConfig(), N_STATES, N_ACTIONS,
                                                   np.random.default_rng(0)).state_dict())
    with pytest.raises(CheckpointError, match='a q_network checkpoint, not a3c_learner'):
        learner.load(foreign)
    text = tmp_path / 'notes.npz'
    text.write_text('not numpy')
    with pytest.raises(CheckpointError, match=r'not a checkpoint \(.npz\) of this project'):
        learner.load(str(text))
    deeper = ActorCriticLearner(ActorCriticConfig(hidden_units=4), N_STATES, N_ACTIONS, 0)
    saved = str(tmp_path / 'deeper.npz')
    deeper.save(saved)
    before = flatten(learner.params)
    with pytest.raises(ValueError, match='hidden_units / use_bias differ'):
        learner.load(saved)
    bigger = ActorCriticLearner(learner.config, N_STATES + 1, N_ACTIONS, 0)
    bigger.save(saved)
    with pytest.raises(ValueError, match='saved for 6 states x 3 actions'):
        learner.load(saved)
    assert np.array_equal(flatten(learner.params), before) and learner.version == 0


# --- the worker behind the agent's Algorithm protocol -------------------------------------------

def test_the_worker_is_an_agent_algorithm_and_checkpoints_like_one(tmp_path):
    from rl_agent_node import checkpoints
    from rl_agent_node.algorithm import Algorithm
    from rl_agent_node.algorithms import ALGORITHMS, build_algorithm
    description = {'env_id': 'FrozenLake-v1', 'observation_space': {'type': 'Discrete', 'n': 16},
                   'action_space': {'type': 'Discrete', 'n': 4}}
    entry = ALGORITHMS['a3c_worker']
    assert entry.sends_gradients and not entry.needs_model and not entry.per_row
    worker = build_algorithm('a3c_worker', entry.config_cls(), description, 3, 2)
    assert isinstance(worker, Algorithm) and worker.epsilon is None and worker.counts() is None
    assert not worker.ready and np.allclose(worker.table(), 0.25)     # uniform until set
    learner = ActorCriticLearner(worker.config, 16, 4, seed=0)
    worker.set_parameters(*learner.parameters())
    # Rows of any env stream the agent follows (numbered one after the other) are served.
    worker.learn(Transitions.of([0, 9], [0, 1], [1, 2], [0.0, 1.0], [4, 2], [False, True]))
    assert worker.pending() == {0: 1, 9: 0} and len(worker.take_gradients()) == 1
    assert np.allclose(worker.table(), learner.policy())
    path = str(tmp_path / 'worker.npz')
    checkpoints.save(path, checkpoints.AgentState('a3c_worker', 5, 6), worker)
    state, algo_state = checkpoints.load(path)
    twin = build_algorithm('a3c_worker', entry.config_cls(), description, 99, 2)
    twin.load_state_dict(algo_state)
    assert state.train_episodes_done == 5 and twin.version == worker.version
    assert np.array_equal(twin.table(), worker.table())
    assert np.array_equal(twin.act([0, 1], [3, 3]), worker.act([0, 1], [3, 3]))  # same draws
    with pytest.raises(ValueError, match='a q_learning state'):
        twin.load_state_dict(dict(algo_state, algorithm='q_learning'))


def test_the_learner_takes_the_flat_wire_form_and_counts_what_it_refuses():
    learner, worker = learner_and_worker()
    gradient = one_gradient(worker)
    assert learner.apply_flat(gradient.version, gradient.transitions,
                              flatten(gradient.arrays)) == 0
    with pytest.raises(GradientRejected, match='need 20'):
        learner.apply_flat(1, 1, np.zeros(7))
    learner.reject('malformed')
    assert learner.rejected == {'shape': 1, 'malformed': 1} and learner.version == 1
