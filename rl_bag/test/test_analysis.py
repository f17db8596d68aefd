"""Analysis from the file alone: numbers, outputs, and clear failures on bad files."""
import csv
import subprocess
import sys

import numpy as np
import pytest
from bag_fixtures import RunBag, description, episode_stats, float64_multi_array
from lifecycle_msgs.msg import TransitionEvent
from rclpy.serialization import serialize_message

from rl_bag.metadata import TopicInfo
from rl_bag.plots import write_report
from rl_bag import bag_cli
from rl_bag.run_data import load_run
from rl_bag.summary import summary, summary_text
from rl_bag.writer import BagWriter
from rl_msgs_py import codec
from rl_runtime.msgdefs import DefinitionSource

SOURCE = DefinitionSource()
T0 = 1_700_000_000_000_000_000
PNG = b'\x89PNG\r\n\x1a\n'


def make_run_bag(path, episodes=300, close=True):
    writer = BagWriter(str(path))
    for name, kind in (('description', 'std_msgs/msg/String'),
                       ('episode_stats', 'std_msgs/msg/Float64MultiArray'),
                       ('q_table', 'std_msgs/msg/Float64MultiArray'),
                       ('reward', 'std_msgs/msg/Float64MultiArray')):
        writer.add_topic(TopicInfo(f'/lab/{name}', kind), SOURCE.get(kind))
    writer.add_metadata('rl_bag.parameters', {'node': '/lab/agent_node',
                                               'parameters': '{"seed": 5}'})
    writer.write('/lab/description', description(), T0, T0, 1)
    rng = np.random.default_rng(0)
    t, rows, step = T0, [], 0
    for ep in range(episodes):
        length = int(rng.integers(2, 20))
        for k in range(length):
            t += 1_000_000
            step += 1
            writer.write('/lab/reward', serialize_message(codec.encode_reward(
                codec.make_reward_batch(0, ep, k + 1, 0.0, False, False))), t, t, step)
        ret = float(rng.random() < min(0.9, ep / episodes))
        evaluation = ep >= episodes - 50
        rows.append(dict(env_index=0, episode_id=ep, length=length, evaluation=evaluation,
                         epsilon=0.0 if evaluation else 0.99 ** ep, success_rate=0.0,
                         **{'return': ret}))
        window = [r['return'] > 0 for r in rows if r['evaluation'] == evaluation][-100:]
        rows[-1]['success_rate'] = float(np.mean(window))
        writer.write('/lab/episode_stats', episode_stats([rows[-1]]), t, t, ep + 1)
        if ep % 100 == 99:
            q = np.zeros((16, 4))
            q[np.arange(16), np.arange(16) % 4] = np.linspace(0, 1, 16)
            writer.write('/lab/q_table', float64_multi_array(q.tolist(), 'state', 'action'),
                         t, t, ep // 100 + 1)
        if ep % 20 == 0:
            writer.flush()
    if close:
        writer.close()
    return writer, rows


def test_numbers_agree_with_the_agents_episode_statistics(tmp_path):
    _, rows = make_run_bag(tmp_path / 'run')
    run = load_run(str(tmp_path / 'run'))
    stats = summary(run)
    assert run.namespace == '/lab'
    assert stats['episodes'] == 300 and stats['eval_episodes'] == 50
    assert stats['steps'] == sum(r['length'] for r in rows) == stats['step_messages'] \
        == stats['env_steps']
    assert stats['final_success_rate_train'] == rows[249]['success_rate']
    assert stats['final_success_rate_eval'] == rows[-1]['success_rate']
    assert stats['seeds'] == {'/lab/agent_node': 5}
    assert stats['sequence_missing'] == {} and stats['gaps'] == []
    assert stats['throughput_steps_per_s'] == pytest.approx(1000, rel=0.01)

    paths, _ = write_report(run, str(tmp_path / 'out'))
    for key in ('learning_curve', 'q_table'):
        assert open(paths[key], 'rb').read(8) == PNG
    with open(paths['csv']) as f:
        table = list(csv.DictReader(f))
    assert [float(r['return']) for r in table] == [r['return'] for r in rows]
    assert [int(r['length']) for r in table] == [r['length'] for r in rows]
    assert [float(r['success_rate']) for r in table] == [r['success_rate'] for r in rows]
    # Our running rate, recomputed from returns, equals the agent's own.
    assert [float(r['running_success_rate']) for r in table] == \
        pytest.approx([r['success_rate'] for r in rows])
    text = open(paths['summary']).read()
    assert 'Episodes:             300 (250 train, 50 eval)' in text


def test_throughput_is_env_steps_per_second_of_stepping_counted_row_by_row(tmp_path):
    """Each reward message carries one row per env of its batch; a republished message
    repeats steps already counted. 8 envs, a batch every millisecond: 8000 env steps/s."""
    bag = RunBag(tmp_path / 'batched')
    envs, batches = 8, 300
    bag.publish('episode_stats', codec.encode_episode_stats([dict(
        env_index=0, episode_id=0, length=3, evaluation=False, epsilon=0.5, success_rate=0.0,
        **{'return': 0.0})]))
    stepped = 0
    for b in range(batches):
        # Every env at its own step of its own episode: episodes of 10 steps, staggered.
        step = (np.arange(envs) + b) % 10 + 1
        episode = (np.arange(envs) + b) // 10
        message = codec.encode_reward(codec.make_reward_batch(
            np.arange(envs), episode, step, 0.0, False, step == 10))
        bag.publish('reward', message)
        stepped += envs
        if b % 50 == 49:
            bag.publish('reward', message)       # republished: the same rows again
    bag.close()
    run = load_run(str(tmp_path / 'batched'))
    stats = summary(run)
    assert stats['env_steps'] == stepped == envs * batches
    assert stats['step_messages'] == batches + batches // 50
    # One message a millisecond: from the first reward message to the last.
    span = (batches + batches // 50 - 1) / 1000
    assert stats['stream_seconds'] == pytest.approx(span)
    assert stats['throughput_steps_per_s'] == pytest.approx((stepped - envs) / span)
    assert f'{(stepped - envs) / span:.1f} env steps/s over' in summary_text(stats)


def test_the_agents_own_count_of_its_steps_is_its_last_diagnostics_in_the_bag(tmp_path):
    bag = RunBag(tmp_path / 'counted')
    bag.publish('episode_stats', codec.encode_episode_stats([dict(
        env_index=0, episode_id=0, length=3, evaluation=False, epsilon=0.5, success_rate=0.0,
        **{'return': 0.0})]))

    def agent(train, evaluation, seconds):
        return codec.encode_diagnostics(f'{bag.ns}/agent_node: env input', {
            'train_steps': train, 'train_step_seconds': '2.000000',
            'evaluation_steps': evaluation, 'evaluation_step_seconds': f'{seconds:.6f}'})
    bag.publish('diagnostics', agent(4000, 0, 0.0))
    bag.publish('diagnostics', agent(5000, 1200, 0.5))
    bag.publish('diagnostics', codec.encode_diagnostics(     # the env's: not the agent's
        f'{bag.ns}/env_node: action input', {'steps': 6200}))
    bag.close()
    run = load_run(str(tmp_path / 'counted'))
    assert (run.agent_stepping('train').steps, run.agent_stepping('eval').steps) == (5000, 1200)
    assert ("Agent's env steps:    training 5000 env steps in 2.0 s of stepping, 2500 steps/s; "
            'evaluation 1200 env steps in 0.5 s of stepping, 2400 steps/s') \
        in summary_text(summary(run))


def test_a_silent_stream_is_a_gap_and_a_nodes_lifecycle_events_are_not(tmp_path):
    """A managed node's transition events come at start-up and at the stop, the whole run
    apart; the reward stream's 3 s stall is the one gap."""
    bag = RunBag(tmp_path / 'gaps')
    event = 'lifecycle_msgs/msg/TransitionEvent'
    topic = f'{bag.ns}/env_node/transition_event'
    bag.writer.add_topic(TopicInfo(topic, event), SOURCE.get(event))
    for k in range(3):
        bag.writer.write(topic, serialize_message(TransitionEvent()), T0 + k, T0 + k, k + 1)
    bag.publish('episode_stats', codec.encode_episode_stats([dict(
        env_index=0, episode_id=0, length=3, evaluation=False, epsilon=0.5, success_rate=0.0,
        **{'return': 0.0})]))
    for step in range(1, 301):
        if step == 150:
            bag.t += 3_000_000_000
        bag.publish('reward', codec.encode_reward(codec.make_reward_batch(
            0, 0, step, 0.0, False, False)))
    for k in range(3):
        bag.writer.write(topic, serialize_message(TransitionEvent()), bag.t + k, bag.t + k,
                         k + 4)
    bag.close()
    stats = summary(load_run(str(tmp_path / 'gaps')))
    assert [(t, round(g, 3)) for t, _, g in stats['gaps']] == [('/lab/reward', 3.001)]


def run_cli(*args):
    return subprocess.run([sys.executable, '-m', 'rl_bag.bag_cli', 'analyze', *args],
                          capture_output=True, text=True, timeout=120)


def test_a_bag_cut_off_by_a_crash_is_analysed_with_a_recovery_note(tmp_path):
    writer, rows = make_run_bag(tmp_path / 'crash', close=False)
    # Stop as a SIGKILL would: no summary, no footer, the chunk in progress lost.
    result = run_cli(str(tmp_path / 'crash'), '-o', str(tmp_path / 'out'))
    assert result.returncode == 0, result.stderr
    assert 'NOT closed properly' in result.stdout and 'recovered' in result.stdout
    episodes = int(result.stdout.split('Episodes:')[1].split()[0])
    assert 280 <= episodes <= 300
    writer.close()


@pytest.mark.parametrize('content', [b'', b'not an mcap file\n' * 20, b'\x89MCAP0\r\n\x01',
                                     b'\x89MCAP'])
def test_bad_files_end_with_a_message_and_no_traceback(tmp_path, content, capsys,
                                                       monkeypatch):
    path = tmp_path / 'bad.mcap'
    path.write_bytes(content)
    monkeypatch.chdir(tmp_path)
    for verb in ('analyze', 'info'):
        assert bag_cli.main([verb, str(path)]) == 1      # a sentence, not an exception
        err = capsys.readouterr().err
        assert err.count('\n') == 1 and str(path) in err
        if len(content) == 5:
            assert 'too short to be an MCAP file (truncated?)' in err


def test_truncated_and_garbled_real_bags_never_crash(tmp_path):
    make_run_bag(tmp_path / 'good')
    data = (tmp_path / 'good' / 'good_0.mcap').read_bytes()
    rng = np.random.default_rng(1)
    for i in range(6):
        garbled = bytearray(data[:int(rng.integers(9, len(data)))])
        for _ in range(int(rng.integers(0, 4))):
            garbled[int(rng.integers(8, len(garbled)))] = int(rng.integers(0, 256))
        path = tmp_path / f'bad{i}.mcap'
        path.write_bytes(bytes(garbled))
        result = run_cli(str(path), '-o', str(tmp_path / f'out{i}'))
        assert 'Traceback' not in result.stderr, result.stderr
        assert result.returncode in (0, 1)


def test_info_lists_topics_counts_and_duration(tmp_path):
    make_run_bag(tmp_path / 'run', episodes=100)
    result = subprocess.run([sys.executable, '-m', 'rl_bag.bag_cli', 'info', str(tmp_path / 'run')],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith('Files:             run_0.mcap\n')      # no blank line
    assert 'Storage id:        mcap' in result.stdout
    assert 'Topic: /lab/episode_stats | Type: std_msgs/msg/Float64MultiArray | Count: 100' \
        in result.stdout.replace('  |', ' |').replace('   ', ' ')
