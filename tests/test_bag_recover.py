"""A recorder killed mid-run: recover and reindex give a bag every reader reads whole."""
import os
import signal
import subprocess
from collections import Counter

from bag_helpers import run_training
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from rl_bag.reader import Bag
from rl_bag.launch import bag_command


def run_tool(name, *args):
    result = subprocess.run([*bag_command(name), *map(str, args)],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    return result.stdout


def test_sigkill_then_recover_and_reindex(run_harness, tmp_path):
    bag = tmp_path / 'killed'
    recorder, env, agent, monitor = run_training(run_harness, bag, episodes=100000)
    # (400: the agent's episode rows go out coalesced, so the bag is mostly the stream's.)
    assert monitor.spin_until(lambda: len(monitor.episodes) >= 400, 300)
    os.killpg(recorder.pid, signal.SIGKILL)
    recorder.wait(10)
    for proc in (agent, env):
        proc.stop()
    # (and the room it kept to close the bag on a full disk, which recover deletes)
    assert sorted(os.listdir(bag)) == ['.reserve', 'killed_0.mcap']

    tolerant = Bag(str(bag))
    expected = Counter(m.topic for m in tolerant.messages())
    assert not tolerant.complete and sum(expected.values()) > 1000

    out = run_tool('recover', bag)
    print(out)
    assert 'rewrote it complete' in out and 'killed_0.mcap.damaged' in out
    out = run_tool('reindex', bag)
    print(out)
    # (topics with messages, and any recorded without one, e.g. a transition_event)
    topics = int(out.split(' messages on ')[1].split()[0])
    assert f'{sum(expected.values())} messages on ' in out and topics >= len(expected)
    assert sorted(os.listdir(bag)) == ['killed_0.mcap', 'killed_0.mcap.damaged',
                                       'metadata.yaml']

    with AnyReader([bag]) as reader:
        assert reader.message_count == sum(expected.values())
        assert Counter(c.topic for c, _, _ in reader.messages()) == expected
    with open(bag / 'killed_0.mcap', 'rb') as f:
        seeking = make_reader(f)
        assert seeking.get_summary().statistics.message_count == sum(expected.values())
        assert Counter(c.topic for _, c, _ in seeking.iter_messages()) == expected
    repaired = Bag(str(bag))
    assert Counter(m.topic for m in repaired.messages()) == expected and repaired.complete
