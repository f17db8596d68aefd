"""The learners in process are reproducible bit for bit, and the study's command line runs."""
import csv
import os

import numpy as np
import pytest

from rl_agent_node.algorithms import ALGORITHMS
from rl_env_node.envs.frozen_lake import FrozenLakeConfig
from rl_experiments import learning_study
from rl_experiments.in_process import run_in_process

SCHEDULES = [dict(learning_rate_schedule='constant'),
             dict(learning_rate_schedule='decay', learning_rate_decay=0.999),
             dict(learning_rate_schedule='visits', learning_rate_exponent=0.7)]


@pytest.mark.parametrize('algorithm', ['q_learning', 'double_q_learning', 'expected_sarsa'])
@pytest.mark.parametrize('schedule', SCHEDULES, ids=lambda s: s['learning_rate_schedule'])
def test_two_in_process_runs_with_the_same_seeds_are_bit_identical(algorithm, schedule):
    config = ALGORITHMS[algorithm].config_cls(epsilon_decay=0.99, **schedule)
    runs = [run_in_process(FrozenLakeConfig(), 4, algorithm, config, 4, 150,
                           checkpoint_every=50, num_envs=8) for _ in range(2)]
    a, b = runs
    assert a.returns == b.returns and a.lengths == b.lengths
    assert a.checkpoints == b.checkpoints
    assert np.array_equal(a.algo.table(), b.algo.table())
    state_a, state_b = a.algo.state_dict(), b.algo.state_dict()
    assert np.array_equal(state_a['visits'], state_b['visits'])
    assert state_a['learning_rate'] == state_b['learning_rate']
    other = run_in_process(FrozenLakeConfig(), 5, algorithm, config, 5, 150, num_envs=8)
    assert not np.array_equal(other.algo.table(), a.algo.table())


def test_the_study_writes_its_tables(tmp_path):
    out = str(tmp_path / 'study')
    assert learning_study.main(['--maps', '4x4', '--configs', 'q_decay', 'double_q_decay',
                                '--seeds', '2', '--episodes', '300', '--num-envs', '8',
                                '--evaluate-every', '100', '--min-train-episodes', '100',
                                '--jobs', '1', '--out', out]) == 0
    for name in ('runs.csv', 'curves.csv', 'summary.csv', 'summary.md', 'learning.png'):
        assert os.path.getsize(os.path.join(out, name)) > 0
    with open(os.path.join(out, 'runs.csv')) as f:
        rows = list(csv.DictReader(f))
    assert [(r['config'], r['seed']) for r in rows] == \
        [('q_decay', '0'), ('q_decay', '1'), ('double_q_decay', '0'), ('double_q_decay', '1')]
    assert all(0.0 <= float(r['final_ratio']) <= 1.0 + 1e-9 for r in rows)
    with open(os.path.join(out, 'curves.csv')) as f:
        assert len(list(csv.DictReader(f))) == 4 * 3      # 300 episodes / 100 per evaluation
    # From the files alone: the same summary.
    first = open(os.path.join(out, 'summary.md')).read()
    assert learning_study.main(['--summarize', '--maps', '4x4', '--configs', 'q_decay',
                                'double_q_decay', '--out', out]) == 0
    assert open(os.path.join(out, 'summary.md')).read() == first
    # --append adds a configuration and keeps the runs already there.
    assert learning_study.main(['--maps', '4x4', '--configs', 'expected_sarsa_decay',
                                '--seeds', '1', '--episodes', '200', '--num-envs', '8',
                                '--jobs', '1', '--append', '--out', out]) == 0
    with open(os.path.join(out, 'runs.csv')) as f:
        assert [r['config'] for r in csv.DictReader(f)] == \
            ['q_decay', 'q_decay', 'double_q_decay', 'double_q_decay', 'expected_sarsa_decay']
    assert 'expected_sarsa_decay' in open(os.path.join(out, 'summary.md')).read()
