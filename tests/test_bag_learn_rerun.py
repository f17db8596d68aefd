"""Reusing a bag of a real run through the nodes: learn offline from it (and start an agent node
from what was learned), rerun it exactly, and see a tampered one differ and be refused."""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest
import rclpy
from bag_helpers import copy_with_metadata, record_training

from rl_agent_node import checkpoints
from rl_agent_node.q_learning import QLearning
from rl_bag.metadata import PARAMETERS_RECORD, RUN_RECORD
from rl_bag.offline import METHODS, TRAIN, agent_config, learning_batches, read_stream, replay
from rl_bag.rerun import compare_streams
from rl_runtime.run_launch import RunDescription

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NS = '/learnbag'
# The tests share module-scoped runs: on parallel workers they stay on one (make test).
pytestmark = pytest.mark.xdist_group(__name__)
TRAIN_EPISODES, EVAL_EPISODES = 300, 20


@pytest.fixture(scope='module')
def recorded(module_domain, tmp_path_factory):
    """A short seeded slippery 4x4 training run that ends its training by itself, recorded."""
    rclpy.init()
    try:
        return record_training(module_domain, tmp_path_factory.mktemp('recorded'), RunDescription(
            NS, {'seed': 2}, {'seed': 7, 'train_episodes': TRAIN_EPISODES,
                              'epsilon_decay': 0.99, 'q_table_every': 100}),
            EVAL_EPISODES, 600)
    finally:
        rclpy.try_shutdown()


def learn(bag, out, method):
    proc = subprocess.run([sys.executable, '-m', 'rl_bag.bag_cli', 'learn', str(bag), '--out',
                           str(out), '--method', method, '--passes', '10'],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc.stdout


def values(text: str, method: str) -> tuple[float, float]:
    offline = float(re.search(rf'offline \({method}[^)]*\) +([0-9.]+)', text).group(1))
    online = float(re.search(r"online \(the bag's last q_table\) +([0-9.]+)", text).group(1))
    return offline, online


@pytest.fixture(scope='module')
def offline(recorded, tmp_path_factory):
    out = tmp_path_factory.mktemp('offline')
    return {m: (out / f'{m}.npz', learn(recorded, out / f'{m}.npz', m)) for m in METHODS}


def test_the_bag_holds_every_transition_the_agent_learned_from(recorded):
    stream = read_stream(str(recorded))
    data = stream.transitions()
    train = data.select(data.modes == TRAIN)
    config, seed, _ = agent_config(stream)
    assert seed == 7
    learner = QLearning(config, 16, 4, seed=seed)
    replay(learner, learning_batches(train.transitions, train.groups))
    # Replayed once with the agent's own update and parameters, the training transitions
    # give exactly the Q-table the agent published when its training ended.
    assert np.array_equal(learner.q, stream.q_table)
    assert len({(i, e) for i, e in zip(train.transitions.rows, train.episodes)}) == \
        TRAIN_EPISODES


@pytest.mark.parametrize('method', METHODS)
def test_offline_learning_gets_within_005_of_the_online_agent(offline, method):
    path, text = offline[method]
    offline_value, online_value = values(text, method)
    assert offline_value >= online_value - 0.05, text
    assert offline_value <= 0.744 + 1e-9      # the optimum bounds every policy
    state, algorithm_state = checkpoints.load(str(path))
    assert state.algorithm == 'q_learning' and algorithm_state['table_q'].shape == (16, 4)


def test_an_agent_node_starts_from_the_offline_checkpoint(run_harness, offline):
    path, _ = offline['fitted_q']
    saved = checkpoints.load(str(path))[1]['table_q']
    ns = '/from_bag'
    run_harness.start_env(namespace=ns, parameters={'seed': 1})
    agent = run_harness.start_agent(namespace=ns, parameters={
        'load_path': str(path), 'mode': 'eval', 'q_table_every': 0})
    monitor = run_harness.monitor(ns)
    assert monitor.spin_until(lambda: len(monitor.evaluation_episodes()) >= 3, 120), \
        run_harness.log(agent)
    assert 'started from' in run_harness.log(agent)
    # Back to training: the snapshot at the mode change is the table loaded (nothing is
    # learned while evaluating).
    monitor.set_agent_parameters(mode='train')
    assert monitor.spin_until(lambda: monitor.q_tables, 30)
    assert np.array_equal(monitor.q_tables[0], saved)


def rerun(bag, module_domain, tmp_path, *args):
    return subprocess.run([sys.executable, '-m', 'rl_bag.bag_cli', 'rerun', str(bag), '--output',
                           str(tmp_path / 'rerun'), '--log-dir', str(tmp_path / 'log'), *args],
                          env=module_domain, cwd=ROOT, capture_output=True, text=True, timeout=900)


def test_a_rerun_reproduces_the_recorded_stream(recorded, module_domain, tmp_path):
    proc = rerun(recorded, module_domain, tmp_path, '--namespace', '/rerun_same')
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out
    assert f'train_episodes {TRAIN_EPISODES}' in out
    assert 'Result:         IDENTICAL' in out
    # The rerun's own bag, read back: every recorded row, the same.
    result = compare_streams(read_stream(str(recorded)),
                             read_stream(str(tmp_path / 'rerun'), '/rerun_same'))
    assert result.identical
    assert all(recorded_rows == rerun_rows > 1000
               for recorded_rows, rerun_rows in result.rows.values())


def test_a_tampered_bag_is_refused_then_rerun_with_force_shows_the_first_difference(
        recorded, module_domain, tmp_path):
    def tamper(name, data):
        if name == RUN_RECORD:
            data['git_commit'] = '1' * 40
        if name == PARAMETERS_RECORD and data['node'] == f'{NS}/agent_node':
            parameters = json.loads(data['parameters'])
            parameters['seed'] = 8
            data['parameters'] = json.dumps(parameters)
        return data
    bag = copy_with_metadata(recorded, tmp_path / 'tampered', tamper)
    proc = rerun(bag, module_domain, tmp_path, '--namespace', '/rerun_refused')
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert 'rerun: refused: the bag was recorded at git commit 111111111111' in proc.stderr
    assert not (tmp_path / 'rerun').exists()

    proc = rerun(bag, module_domain, tmp_path, '--namespace', '/rerun_forced', '--force')
    out = proc.stdout + proc.stderr
    assert proc.returncode == 3, out
    assert 'agent seed 8' in out and 'Forced:' in out
    result = compare_streams(read_stream(str(recorded)),
                             read_stream(str(tmp_path / 'rerun'), '/rerun_forced'))
    assert not result.identical and result.first.topic == 'action'
    assert f'the first at {result.first.text()}' in out
