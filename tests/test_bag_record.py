"""Recording a real training run: third-party readers, rosbag2 layout, zero loss, crashes."""
import os
import signal
import subprocess
import sys
import time
from collections import defaultdict

import yaml
from bag_helpers import LATCHED, NS, expected_schema, run_training, type_hash
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from rl_bag.reader import Bag
from rl_msgs_py import codec, contract
from rl_runtime.qos_profiles import parse_profiles


def test_a_training_run_is_recorded_completely_and_reads_like_a_rosbag2_bag(run_harness,
                                                                            tmp_path):
    bag = tmp_path / 'training'
    recorder, env, agent, monitor = run_training(run_harness, bag, episodes=300)
    assert monitor.spin_until(lambda: len(monitor.evaluation_episodes()) >= 20, 600), \
        f'{len(monitor.episodes)} episodes'
    for proc in (agent, env):
        assert proc.stop() == 0
    assert recorder.stop() == 0, run_harness.log(recorder)
    assert sorted(os.listdir(bag)) == ['metadata.yaml', 'training_0.mcap']

    # --- rosbags decodes every message; its counts are metadata.yaml's ---
    with AnyReader([bag]) as reader:
        counts = defaultdict(int)
        by_topic = defaultdict(list)
        for connection, timestamp, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            counts[connection.topic] += 1
            by_topic[connection.topic].append((timestamp, msg))
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    # (a topic recorded without a message, e.g. a transition_event before the recorder
    # matched, is listed with 0, as rosbag2 lists it; a reader yields nothing of it)
    assert {t['topic_metadata']['name']: t['message_count']
            for t in info['topics_with_message_count'] if t['message_count']} == dict(counts)
    assert info['message_count'] == sum(counts.values())
    leaves = {t.rsplit('/', 1)[1] for t in counts}
    run_topics = {'state', 'reward', 'action', 'description', 'model', 'episode_stats',
                  'q_table', 'diagnostics'}
    # An agent may also publish the counts its algorithm learns from, the nodes the live
    # view's map and markers, and their lifecycle transitions.
    assert run_topics <= leaves <= run_topics | {'action_counts', 'map', 'env_markers',
                                                 'policy_markers', 'transition_event'}

    # --- mcap_ros2 decodes every message from the schema text alone ---
    with open(bag / 'training_0.mcap', 'rb') as f:
        mcap = make_reader(f, decoder_factories=[DecoderFactory()])
        assert mcap.get_header().profile == 'ros2'
        summary = mcap.get_summary()
        decoded = sum(1 for _ in mcap.iter_decoded_messages())
        names = [m.name for m in mcap.iter_metadata()]
    assert decoded == sum(counts.values())
    for channel in summary.channels.values():
        schema = summary.schemas[channel.schema_id]
        assert schema.encoding == 'ros2msg' and channel.message_encoding == 'cdr'
        assert schema.data.decode() == expected_schema(schema.name), channel.topic
        assert channel.metadata['topic_type_hash'] == type_hash(schema.name)
        offered = parse_profiles(channel.metadata['offered_qos_profiles'])
        leaf = channel.topic.rsplit('/', 1)[1]
        assert offered and all(p.reliability == 'reliable' for p in offered)
        assert all(p.latched == (leaf in LATCHED) for p in offered), channel.topic
    assert qos[f'{NS}/description'][0].durability.name == 'TRANSIENT_LOCAL'
    assert {'rosbag2', 'rl_bag.run', 'rl_bag.packages', 'rl_bag.parameters',
            'rl_bag.env_description'} <= set(names)

    # --- zero loss: publisher sequence numbers 1..N on every single-publisher topic ---
    messages = defaultdict(list)
    for m in Bag(str(bag)).messages():
        messages[m.topic].append(m)
    for topic, items in messages.items():
        times = [m.log_time for m in items]
        assert times == sorted(times), f'log times go backwards on {topic}'
        qos = contract.TOPICS.get(topic.rsplit('/', 1)[1], (None, None))[1]
        if qos is not None and qos.depth == 1:
            continue    # a depth-1 topic (the live view's) keeps only its newest, by design
        if topic.endswith('diagnostics'):   # two publishers: numbers interleave
            continue
        sequences = [m.sequence for m in items]
        # Lifecycle transitions are volatile and begin at configure, which may precede the
        # recorder's match: from its first message on, none may be missing.
        first = sequences[0] if topic.endswith('transition_event') else 1
        assert sequences == list(range(first, first + len(items))), topic

    # --- and the counts equal the nodes' own counters, at every diagnostics message ---
    def published_before(leaf, stamp):
        return sum(1 for m in messages[f'{NS}/{leaf}'] if m.publish_time < stamp)

    def episode_rows_before(stamp):   # the agent coalesces finished episodes' rows
        return sum(len(codec.decode_episode_stats(m.data))
                   for m in messages[f'{NS}/episode_stats'] if m.publish_time < stamp)

    diag_times = {m.data: m.publish_time for m in messages[f'{NS}/diagnostics']}
    checked, agent_episodes = 0, 0
    with AnyReader([bag]) as reader:
        for connection, _, raw in reader.messages(
                [c for c in reader.connections if c.topic.endswith('diagnostics')]):
            stamp = diag_times[bytes(raw)]
            msg = reader.deserialize(raw, connection.msgtype)
            for status in msg.status:
                c = {kv.key: int(kv.value) for kv in status.values
                     if kv.value.isdigit()}   # the counters (not the decimals, the text)
                if 'steps' in c:      # the env: 1 initial state, one per step, one per reset
                    states = published_before('state', stamp)
                    if c['steps'] == 0 and states == 0:
                        continue      # the env had not started its episodes yet
                    # Contract 2's envs reset in the same step (the new episode's first state
                    # rides in the last step's message); before, a reset sent its own state.
                    resets = 0 if contract.CONTRACT_VERSION >= 2 else c['episodes']
                    assert states == 1 + c['steps'] + resets + c['republished']
                    assert c['steps'] <= published_before('reward', stamp) <= \
                        c['steps'] + c['republished']
                elif 'actions' in c:  # the agent (once it follows the env's stream)
                    assert published_before('action', stamp) == c['actions']
                    # (by the mode each was chosen in)
                    assert c['train_steps'] + c['evaluation_steps'] == c['actions']
                    # Rows go out coalesced, flushed before each diagnostics message; but
                    # the recorder's clock for the two topics is the publisher's source
                    # timestamp, so only "never a row before it was counted" is exact here.
                    assert episode_rows_before(stamp) <= c['episodes']
                    agent_episodes = max(agent_episodes, c['episodes'])
                else:
                    continue
                checked += 1
    assert checked >= 4
    # ... and every episode the agent counted is in the bag (it flushes its rows on stopping).
    assert episode_rows_before(2 ** 63) >= agent_episodes > 0

    # --- the run's metadata is enough to repeat it ---
    bag_reader = Bag(str(bag))
    bag_reader.read_all(topics=())
    records = bag_reader.metadata_records()
    params = {d['node']: yaml.safe_load(d['parameters']) for n, d in records
              if n == 'rl_bag.parameters'}
    assert params[f'{NS}/env_node']['seed'] == 3 and params[f'{NS}/agent_node']['seed'] == 3
    assert params[f'{NS}/agent_node']['train_episodes'] == 300
    run = next(d for n, d in records if n == 'rl_bag.run')
    assert len(run['git_commit']) == 40 and run['ros_domain_id'] == os.environ['ROS_DOMAIN_ID']
    packages = next(d for n, d in records if n == 'rl_bag.packages')
    assert '"rl_bag"' in packages['workspace'] and '"numpy"' in packages['python']


def test_sigkill_loses_at_most_the_last_second_and_the_analysis_recovers(run_harness,
                                                                         tmp_path):
    bag = tmp_path / 'killed'
    recorder, env, agent, monitor = run_training(run_harness, bag, episodes=100000,
                                                 flush_period=0.5)
    assert monitor.spin_until(lambda: len(monitor.episodes) >= 150, 300)
    killed_at = time.time_ns()
    os.killpg(recorder.pid, signal.SIGKILL)
    recorder.wait(10)
    for proc in (agent, env):
        proc.stop()
    assert not (bag / 'metadata.yaml').exists()      # as with ros2 bag record

    reader = Bag(str(bag))
    items = defaultdict(list)
    for m in reader.messages():
        items[m.topic].append(m)
    assert not reader.complete and 'not closed' in reader.recovery_note()
    state = items[f'{NS}/state']
    # Readable up to the last flush: everything from the first message on, nothing missing...
    assert [m.sequence for m in state] == list(range(1, len(state) + 1))
    # ...and the last flush was less than a second (plus scheduling slack) before the kill.
    lag = (killed_at - state[-1].log_time) / 1e9
    print(f'last recovered message {lag:.3f} s before SIGKILL')
    assert lag < 1.5

    for verb in ('analyze', 'info'):
        args = [str(bag)] + (['-o', str(tmp_path / 'analysis')] if verb == 'analyze' else [])
        result = subprocess.run([sys.executable, '-m', 'rl_bag.bag_cli', verb, *args],
                                capture_output=True, text=True, timeout=300)
        assert result.returncode == 0, result.stderr
        assert 'recovered' in result.stdout, result.stdout
    assert 'NOT closed properly' in (tmp_path / 'analysis' / 'summary.txt').read_text()
    assert (tmp_path / 'analysis' / 'learning_curve.png').stat().st_size > 0
