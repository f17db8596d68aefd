"""Rerunning a bag, the parts without a graph: what is started with which parameters, when a
rerun is refused, and the row-by-row comparison of two recordings of a run."""
from __future__ import annotations

import os
import subprocess
import sys

import pytest
from stream_fixtures import recorded_run

from rl_bag.metadata import git_state
from rl_bag.offline import read_stream
from rl_bag.rerun import CannotRerun, compare_streams, plan_rerun
from rl_msgs_py import contract

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
HERE = git_state(ROOT)


def here_run(**changes):
    return dict({'git_commit': HERE['git_commit'], 'git_dirty': 'false'}, **changes)


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    base = tmp_path_factory.mktemp('rerun')
    recorded_run(base / 'a', train=40, evaluations=5, run=here_run())
    # The same run, republishing every 5th step and going on for longer.
    recorded_run(base / 'b', train=40, evaluations=9, republish_every=5, run=here_run())
    # Another agent seed.
    recorded_run(base / 'c', train=40, evaluations=5, agent={'seed': 4}, run=here_run())
    return base


def test_the_same_run_compares_identical_whatever_was_republished_or_run_on(bags):
    a, b = read_stream(str(bags / 'a')), read_stream(str(bags / 'b'))
    assert b.state.repeated > 0 and a.state.repeated == 0
    result = compare_streams(a, b)
    assert result.identical and result.first is None
    assert result.rows['action'][0] == result.rows['action'][1] == len(a.action)
    # The other way round the longer run's rows past the shorter one's end are missing.
    backwards = compare_streams(b, a)
    assert not backwards.identical and backwards.first.rerun is None


def test_another_seed_shows_where_the_runs_part(bags):
    a, c = read_stream(str(bags / 'a')), read_stream(str(bags / 'c'))
    result = compare_streams(a, c)
    assert not result.identical
    first = result.first
    assert first.topic == 'action' and first.recorded != first.rerun
    # Nothing differs before it: the same env seed gives the same start, and the same rows
    # up to the first action the other seed chooses differently.
    earlier = [d for d in result.differences if d.order() < first.order()]
    assert earlier == []
    assert first.text().startswith(f'env 0, episode {first.episode_id}, step '
                                   f'{first.step_id}: action recorded ')


def test_rows_a_recording_lost_are_told_apart_from_rows_that_differ(bags, tmp_path):
    recorded_run(tmp_path / 'lossy', train=40, evaluations=5, lose_every=9, run=here_run())
    a, lossy = read_stream(str(bags / 'a')), read_stream(str(tmp_path / 'lossy'))
    assert set(lossy.lost) == {'state'} and lossy.lost['state'] > 10
    result = compare_streams(a, lossy)
    assert not result.identical and result.only_lost_rows
    # A lost state message takes its rows (two where an episode ended) with it.
    assert result.differing['reward'] == result.differing['action'] == 0
    assert lossy.lost['state'] <= result.differing['state'] <= 2 * lossy.lost['state']
    assert result.first.rerun is None and result.lost == ({}, lossy.lost)
    # Rows that differ in value are never put down to a loss.
    assert not compare_streams(read_stream(str(bags / 'c')), lossy).only_lost_rows


def test_the_plan_starts_the_recorded_parameters_without_touching_the_run_s_files(bags):
    stream = read_stream(str(bags / 'a'))
    plan = plan_rerun(stream, ROOT)
    assert plan.refusals == []
    assert plan.env_parameters['seed'] == 1 and plan.agent_parameters['seed'] == 3
    assert plan.train_episodes == 40
    assert plan.targets == {0: max(e for _, _, e, _ in stream.state.keys.tolist())}
    assert any('contract version 2: read by these nodes' in c for c in plan.checks)


def test_refused_for_another_commit_or_contract_and_a_missing_checkpoint(tmp_path):
    recorded_run(tmp_path / 'old', train=5, evaluations=1,
                 run=here_run(git_commit='0' * 40),
                 agent={'load_path': str(tmp_path / 'gone.npz'), 'save_path': 'mine.npz',
                        'checkpoint_every': 10, 'env_namespaces': ['/lab/env_a', 'env_b']})
    stream = read_stream(str(tmp_path / 'old'))
    stream.description['contract_version'] = 1
    plan = plan_rerun(stream, ROOT, namespace='/again')
    assert len(plan.refusals) == 3
    assert 'recorded at git commit 000000000000, which this repository does not have' in \
        plan.refusals[0]
    assert f'contract version 1, these nodes read versions {contract.READABLE_VERSIONS_TEXT}' in \
        plan.refusals[1]
    assert 'gone.npz' in plan.refusals[2]
    agent = plan.agent_parameters
    assert agent['save_path'] == '' and agent['checkpoint_every'] == 0 and \
        agent['load_path'] == ''
    assert agent['env_namespaces'] == ['/again/env_a', 'env_b']


def test_notes_for_what_a_rerun_does_not_repeat(tmp_path):
    recorded_run(tmp_path / 'open', train=0, evaluations=0, run=here_run(git_dirty='true'),
                 until_episodes=6)
    plan = plan_rerun(read_stream(str(tmp_path / 'open')), ROOT)
    assert any('train_episodes 0' in n for n in plan.notes)
    assert any('recorded work tree had uncommitted changes' in n for n in plan.notes)


def test_a_bag_without_node_parameters_cannot_be_rerun(tmp_path):
    recorded_run(tmp_path / 'bare', train=3, evaluations=1, parameters=False)
    with pytest.raises(CannotRerun, match='no parameters of the env node and agent node'):
        plan_rerun(read_stream(str(tmp_path / 'bare')), ROOT)


def test_the_command_refuses_before_starting_anything(tmp_path):
    recorded_run(tmp_path / 'old', train=5, evaluations=1, run=here_run(git_commit='0' * 40))
    proc = subprocess.run([sys.executable, '-m', 'rl_bag.bag_cli', 'rerun', str(tmp_path / 'old'),
                           '--log-dir', str(tmp_path / 'log')], capture_output=True,
                          text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert 'rerun: refused: the bag was recorded at git commit 000000000000' in proc.stderr
    assert '--force reruns anyway' in proc.stderr and proc.stdout == ''
    assert not (tmp_path / 'log').exists()


def test_parameters_the_nodes_no_longer_declare_are_left_out_and_new_ones_named(tmp_path):
    # An older build's agent: a budget parameter since removed, no stopping-rule parameters.
    recorded_run(tmp_path / 'older', train=5, evaluations=1, run=here_run(),
                 agent={'max_train_episodes': 5, 'env_namespaces': None})
    stream = read_stream(str(tmp_path / 'older'))
    recorded_agent = set(plan_rerun(stream, ROOT).agent_parameters)
    assert 'max_train_episodes' in recorded_agent

    def declared(kind, recorded):
        names = set(recorded) - {'max_train_episodes', 'use_sim_time'}
        return names | ({'stop_rule', 'env_namespaces'} if kind == 'agent' else set())

    plan = plan_rerun(stream, ROOT, declared=declared)
    assert set(plan.agent_parameters) == recorded_agent - {'max_train_episodes'}
    assert plan.agent_parameters['seed'] == 3 and plan.env_parameters['seed'] == 1
    dropped = [n for n in plan.notes if 'does not declare' in n]
    assert len(dropped) == 1 and dropped[0].endswith('left out: max_train_episodes')
    # env_namespaces was recorded (unset), so only stop_rule is new; rclpy's own stay.
    assert any(n.startswith('the recording predates agent parameters stop_rule:')
               for n in plan.notes)
    assert not any('predates env' in n for n in plan.notes)
