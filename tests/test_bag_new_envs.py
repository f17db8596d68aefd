"""The bag tools on runs of the generic env path: a short recorded run of CliffWalking and Taxi
(our Q-learning agent) and of CartPole (a Box observation, a random Gymnasium client on
RosVectorEnv), each rerun row for row and analysed (counts checked against the bag), learned
from (exact values on the env's model, from its start distribution) or refused, and the
CartPole run played back byte for byte."""
from __future__ import annotations

import csv
import os
import subprocess
import sys

import numpy as np
import pytest
import rclpy
from bag_helpers import record_training, terminated_episodes
from std_msgs.msg import Float64MultiArray, Int64MultiArray
from test_bag_player import Listener

from rl_agent_node import checkpoints
from rl_agent_node.finite_horizon import policy_return
from rl_bag.launch import Recording, bag_command
from rl_bag.offline import read_stream
from rl_bag.reader import Bag
from rl_bag.rerun import compare_streams, step_client
from rl_env_node.envs import gym_env
from rl_msgs_py import codec
from rl_runtime.launching import Launch, ros_arguments
from rl_runtime.monitor import RunMonitor
from rl_runtime.run_launch import RunDescription

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
pytestmark = pytest.mark.xdist_group(__name__)
# env id -> (env node parameters, training episodes): a few seconds each.
AGENT_RUNS = {
    'CliffWalking-v1': ({'env_id': 'CliffWalking-v1', 'num_envs': 2, 'max_episode_steps': 60,
                         'seed': 4}, 16),
    'Taxi-v4': ({'env_id': 'Taxi-v4', 'num_envs': 4, 'max_episode_steps': 60, 'seed': 5}, 24),
}
EVAL_EPISODES = 4
# The Box-observation run: CartPole's vector entry point, random actions of a Gymnasium client.
CARTPOLE, CARTPOLE_ENVS, CARTPOLE_STEPS = 'CartPole-v1', 2, 120


def namespace_of(env_id: str) -> str:
    return '/' + env_id.split('-')[0].lower()


@pytest.fixture(scope='module')
def agent_bags(module_domain, tmp_path_factory):
    """env id -> the bag of a seeded training run of our Q-learning agent on it."""
    bags = {}
    rclpy.init()
    try:
        for env_id, (env_parameters, episodes) in AGENT_RUNS.items():
            work = tmp_path_factory.mktemp(env_id.split('-')[0].lower())
            bags[env_id] = record_training(module_domain, work, RunDescription(
                namespace_of(env_id), env_parameters,
                {'seed': 7, 'train_episodes': episodes, 'epsilon_decay': 0.95,
                 'q_table_every': 10}), EVAL_EPISODES, 300)
    finally:
        rclpy.try_shutdown()
    return bags


def bag_verb(*args, env=None, timeout=300):
    return subprocess.run([sys.executable, '-m', 'rl_bag.bag_cli', *map(str, args)], env=env,
                          cwd=ROOT, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope='module')
def cartpole_bag(module_domain, tmp_path_factory):
    """A CartPole run driven by random actions through RosVectorEnv, recorded the way
    `bag rerun` records a client's run (the recorder matched to every writer first)."""
    work = tmp_path_factory.mktemp('cartpole')
    ns = namespace_of(CARTPOLE)
    recording = Recording(str(work), name='run', namespace=ns, ready_dir=str(work))
    actions = np.random.default_rng(1).integers(2, size=(CARTPOLE_STEPS, CARTPOLE_ENVS))
    rclpy.init()
    try:
        with Launch(str(work / 'log'), module_domain) as launch:
            monitor = RunMonitor(namespace=ns)
            try:
                ended = step_client(launch, monitor, {
                    'env_id': CARTPOLE, 'num_envs': CARTPOLE_ENVS, 'seed': 3}, actions, ns,
                    recording, str(work / 'log'))
                launch.check_alive()
            finally:
                monitor.destroy_node()
                codes = launch.stop_all()
    finally:
        rclpy.try_shutdown()
    assert set(codes.values()) == {0}, codes
    assert ended > 0
    return work / 'run', ended


@pytest.fixture(scope='module')
def bags(agent_bags, cartpole_bag):
    return {**agent_bags, CARTPOLE: cartpole_bag[0]}


def stream_rows(bag, ns: str) -> dict[str, set]:
    """Every distinct row of the first env run's state, reward and action topics."""
    stream = read_stream(str(bag), ns)
    out = {}
    for topic in ('state', 'reward', 'action'):
        rows = stream.topic_rows(topic).of_run(stream.run_ids[0])
        out[topic] = {tuple(k[1:]) + tuple(v) for k, v in zip(rows.keys.tolist(),
                                                              rows.values.tolist())}
    return out


@pytest.mark.parametrize('env_id', [*AGENT_RUNS, CARTPOLE])
def test_a_rerun_reproduces_the_recorded_run_row_for_row(bags, module_domain, tmp_path, env_id):
    bag, ns = bags[env_id], '/rerun_' + env_id.split('-')[0].lower()
    proc = bag_verb('rerun', bag, '--output', tmp_path / 'rerun', '--log-dir', tmp_path / 'log',
                    '--namespace', ns, env=module_domain, timeout=600)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out
    assert 'Result:         IDENTICAL' in out
    if env_id == CARTPOLE:
        assert f'a Gymnasium client, {CARTPOLE_STEPS} steps' in out
    recorded = read_stream(str(bag))
    result = compare_streams(recorded, read_stream(str(tmp_path / 'rerun'), ns))
    assert result.identical
    for topic, (recorded_rows, rerun_rows) in result.rows.items():
        assert recorded_rows == rerun_rows == len(recorded.topic_rows(topic)) > 100, topic
    if env_id == CARTPOLE:   # every observation column is compared, not just the first
        assert recorded.state.values.shape[1] == 4


def test_play_replays_a_box_observation_run_byte_for_byte(bags, run_harness):
    """The player is the same for every env (it replays bytes): CartPole's 4-column state
    rows and its client's actions come out as recorded."""
    from rosbags.highlevel import AnyReader

    bag, ns = bags[CARTPOLE], namespace_of(CARTPOLE)
    topics = {f'{ns}/state': Float64MultiArray, f'{ns}/reward': Float64MultiArray,
              f'{ns}/action': Int64MultiArray}
    run_harness.monitor('/unused')      # initialises rclpy in this process
    listener = Listener(topics)
    try:
        player = run_harness.launch.start('player', [*bag_command('play'), *ros_arguments(
            parameters={'bag': str(bag), 'start_paused': True, 'rate': 4.0,
                        'topics': list(topics)})])
        listener.wait_player_matched(topics)
        assert listener.call('resume').success
        while player.poll() is None:
            listener.spin_for(0.2)
        listener.spin_for(0.5)
        assert player.poll() == 0, run_harness.log(player)
    finally:
        listener.destroy_node()
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic in topics]
        expected = [(c.topic, bytes(raw)) for c, _, raw in reader.messages(conns)]
    for topic in topics:
        want = [data for t, data in expected if t == topic]
        got = [data for t, _, data in listener.got if t == topic]
        assert got == want and len(want) > 50, f'{topic}: {len(got)} of {len(want)}'


def episode_stats(bag) -> list[dict]:
    rows = []
    for message in Bag(str(bag)).messages():
        if message.topic.endswith('/episode_stats'):
            rows += codec.decode_episode_stats(bytes(message.data))
    return rows


def figure(summary: str, name: str) -> str:
    return next(line for line in summary.splitlines() if line.startswith(name + ':')) \
        .split(':', 1)[1].strip()


@pytest.mark.parametrize('env_id', [*AGENT_RUNS, CARTPOLE])
def test_analyze_counts_what_the_bag_holds(bags, tmp_path, env_id):
    bag = bags[env_id]
    proc = bag_verb('analyze', bag, '-o', tmp_path / 'a')
    assert proc.returncode == 0, proc.stderr
    summary = (tmp_path / 'a' / 'summary.txt').read_text()
    stats = episode_stats(bag)
    train = sum(1 for r in stats if not r['evaluation'])
    assert figure(summary, 'Episodes') == \
        f'{len(stats)} ({train} train, {len(stats) - train} eval)'
    rows = stream_rows(bag, namespace_of(env_id))
    steps = figure(summary, 'Steps')
    assert steps.startswith(f'{sum(int(r["length"]) for r in stats)} in finished episodes')
    assert f'{len(rows["reward"])} env steps' in steps
    mean_return = float(figure(summary, 'Mean return/length').split(' / ')[0])
    assert mean_return == pytest.approx(np.mean([r['return'] for r in stats]), abs=1e-3)
    csv_rows = (tmp_path / 'a' / 'episodes.csv').read_text().splitlines()
    assert len(csv_rows) - 1 == len(stats)
    # The goal: CliffWalking's and Taxi's only termination (reaching the goal, a drop-off);
    # CartPole has none (a termination is a fall).
    success = [row['success'] for row in csv.DictReader(csv_rows)]
    if env_id == CARTPOLE:
        assert set(success) == {''}
        assert figure(summary, 'Success rate').startswith('n/a: CartPole has no goal')
        # The client's own statistics say none either (not return > 0: always true here).
        assert all(np.isnan(r['success_rate']) for r in stats)
    else:
        ended = terminated_episodes(bag)
        reached = [int((int(r['env_index']), int(r['episode_id'])) in ended) for r in stats]
        assert success == [str(r) for r in reached]
        train = [r for r, e in zip(reached, stats) if not e['evaluation']]
        assert figure(summary, 'Training success') == \
            f'{np.mean(train):.3f} over all {len(train)} training episodes'
    assert (tmp_path / 'a' / 'learning_curve.png').read_bytes()[:4] == b'\x89PNG'


@pytest.mark.parametrize('env_id', AGENT_RUNS)
def test_learn_prints_the_exact_returns_of_the_env_model(bags, tmp_path, env_id):
    bag = bags[env_id]
    out = tmp_path / 'q.npz'
    proc = bag_verb('learn', bag, '--out', out, '--method', 'fitted_q')
    assert proc.returncode == 0, proc.stderr
    text = proc.stdout
    horizon = AGENT_RUNS[env_id][0]['max_episode_steps']
    assert f'exact expected return within {horizon} steps from the start distribution' in text
    q = checkpoints.load(str(out))[1]['table_q']
    env = gym_env.GymRows(env_id, 1)
    model = gym_env.model(env)
    assert q.shape == (model.n_states, model.n_actions)
    offline = float(text.split('offline (fitted_q)')[1].split()[0])
    assert offline == pytest.approx(policy_return(model, q.argmax(axis=1), horizon), abs=1e-3)
    # The env's own start distribution, independently: Taxi starts in any of 300 states.
    start = np.asarray(env.unwrapped.initial_state_distrib)
    value = np.zeros(model.n_states)
    for _ in range(horizon):    # backward induction of the optimum, by hand
        q_opt = (model.transition * (model.reward + np.where(model.terminal, 0.0, value))
                 ).sum(axis=2)
        q_opt[model.terminal] = 0.0
        value = q_opt.max(axis=1)
    optimum = float(text.split('optimum')[1].split()[0])
    assert optimum == pytest.approx(start @ value, abs=1e-3)


def test_learn_on_a_box_observation_is_refused_in_one_sentence(bags, tmp_path):
    proc = bag_verb('learn', bags[CARTPOLE], '--out', tmp_path / 'q.npz')
    assert proc.returncode == 1
    assert 'learn needs Discrete observation and action spaces' in proc.stderr
    assert "'type': 'Box'" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not (tmp_path / 'q.npz').exists()
