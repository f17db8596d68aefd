"""The bandit demo and the experiments CLI, end to end."""
from __future__ import annotations

import csv
import subprocess
import sys

import pytest

from rl_experiments.bandit_runs import STATED_INSTANCE


def run(args, env=None, timeout=600):
    return subprocess.run([sys.executable, '-m'] + args, env=env, capture_output=True,
                          text=True, timeout=timeout)


def test_experiments_write_csv_and_plot_with_both_bounds(tmp_path):
    out = tmp_path / 'out'
    proc = run(['rl_experiments.bandit_experiments', '--runs', '30', '--horizon', '400',
                '--strategies', 'greedy,ucb1,thompson', '--points', '50', '--out', str(out)])
    assert proc.returncode == 0, proc.stderr
    with open(out / 'summary.csv') as f:
        summary = {row['strategy']: row for row in csv.DictReader(f)}
    assert set(summary) == {'greedy', 'ucb1', 'thompson'}
    assert all(int(r['runs']) == 30 and int(r['horizon']) == 400 for r in summary.values())
    assert float(summary['ucb1']['mean_regret']) < float(summary['ucb1']['ucb1_bound'])
    with open(out / 'regret.csv') as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 3 * 50 and rows[-1]['t'] == '400'
    assert all(float(r['ci95_low']) <= float(r['mean_cumulative_regret'])
               <= float(r['ci95_high']) for r in rows)
    assert (out / 'regret.png').stat().st_size > 10_000
    assert '| thompson |' in proc.stdout


def test_experiments_refuse_bad_parameters(tmp_path):
    proc = run(['rl_experiments.bandit_experiments', '--probs', '0.5,1.2', '--out',
                str(tmp_path)])
    assert proc.returncode == 2 and "'probs'" in proc.stderr
    proc = run(['rl_experiments.bandit_experiments', '--strategies', 'ucb2', '--out',
                str(tmp_path)])
    assert proc.returncode == 2 and 'ucb2' in proc.stderr


def test_experiments_through_the_nodes_match_in_process(ros_domain, tmp_path):
    proc = run(['rl_experiments.bandit_experiments', '--runs', '3', '--horizon', '300',
                '--strategies', 'epsilon_greedy', '--node-seeds', '1', '--out',
                str(tmp_path)], env=ros_domain)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    with open(tmp_path / 'nodes.csv') as f:
        (row,) = csv.DictReader(f)
    assert row['same_counts'] == 'True' and row['same_regret_on_rows_heard'] == 'True'
    assert int(row['regret_rows_heard']) > 250


def test_demo_runs_a_strategy_and_ends_with_the_table(ros_domain, tmp_path):
    proc = run(['rl_bringup.bandit_demo', '--strategy', 'thompson', '--horizon', '600',
                '--log-dir', str(tmp_path)], env=ros_domain)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = proc.stdout
    assert 'cumulative regret' in out and 'pulls/s' in out
    table = out[out.index('true theta'):]
    for arm, theta in enumerate(STATED_INSTANCE):
        assert f'{theta:.3f}' in table
    assert 'final cumulative regret' in out and 'Lai-Robbins' in out and 'Auer' in out
    assert 'identical pulls per arm and regret' in out


@pytest.mark.parametrize('args,name', [
    (['--env', 'probs=[0.2,1.5]', '--env', 'arms=2'], 'probs'),
    (['--env', 'arms=0'], 'arms'),
    (['--strategy', 'epsilon_greedy', '--agent', 'epsilon=-0.1'], 'epsilon'),
    (['--strategy', 'ucb_hoeffding', '--agent', 'p=0'], 'p'),
])
def test_demo_refuses_bad_parameters_naming_them(ros_domain, tmp_path, args, name):
    proc = run(['rl_bringup.bandit_demo', '--log-dir', str(tmp_path)] + args, env=ros_domain)
    assert proc.returncode == 2
    assert f"invalid parameter '{name}'" in proc.stderr
