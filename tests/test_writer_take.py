"""The hot path's take with the writer's GID, through DDS between two participants (two ROS
contexts in this process): what the agent binds a run to, and how it refuses everybody else's
messages without copying them, and how it counts what the middleware dropped unseen
(rl_runtime.writer_ids); and, with publisher processes of their own, how a participant that
floods oversized messages is ignored by DDS."""
import subprocess
import sys
import time

import pytest
import rclpy
from rclpy.context import Context
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64MultiArray

from rl_msgs_py import contract
from rl_runtime import hot_path
from rl_runtime.writer_ids import IGNORE_OVERSIZED_AFTER, dds_participant, participant


@pytest.fixture
def nodes(ros_domain):
    rclpy.init()
    other = Context()
    rclpy.init(context=other)
    reader = rclpy.create_node('reader')
    mine = rclpy.create_node('mine')                       # the reader's participant
    theirs = rclpy.create_node('theirs', context=other)   # another participant
    yield reader, mine, theirs
    for node in (reader, mine, theirs):
        node.destroy_node()
    rclpy.try_shutdown(context=other)
    rclpy.try_shutdown()


def publisher_gids(node, topic: str) -> dict[str, bytes]:
    return {info.node_name: bytes(info.endpoint_gid)
            for info in node.get_publishers_info_by_topic(topic)}


def wait_matched(reader, topic: str, publishers) -> dict[str, bytes]:
    """The GIDs of ``mine`` and ``theirs`` once every publisher has matched the reader and the
    reader's graph knows both writers by their nodes' names."""
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        gids = publisher_gids(reader, topic)
        if {'mine', 'theirs'} <= gids.keys() and \
                all(p.get_subscription_count() for p in publishers):
            return gids
        time.sleep(0.05)
    raise AssertionError(f'not matched on {topic}: {publisher_gids(reader, topic)}')


def test_only_from_hands_other_participants_messages_over_empty(nodes):
    reader, mine, theirs = nodes
    handed = []
    subscription = hot_path.create_hot_subscription(
        reader, Float64MultiArray, 'state', lambda data, gid: handed.append((data, gid)),
        contract.STREAM_QOS, with_writer=True)
    publishers = [node.create_publisher(Float64MultiArray, 'state', contract.STREAM_QOS)
                  for node in (mine, theirs)]
    gids = wait_matched(reader, '/state', publishers)
    deadline = time.monotonic() + 20
    assert participant(gids['mine']) != participant(gids['theirs'])
    payload = {'mine': b'', 'theirs': b''}

    def send_both(value: float):
        for name, pub in zip(('mine', 'theirs'), publishers):
            payload[name] = bytes(serialize_message(
                Float64MultiArray(data=[value] * 1000)))
            pub.publish(payload[name])
        start = len(handed)
        while len(handed) < start + 2 and time.monotonic() < deadline:
            hot_path.drain(subscription)
            time.sleep(0.01)
        return dict((next(n for n, g in gids.items() if g == gid), data)
                    for data, gid in handed[start:])

    # Unbound: every writer's message as it was sent, with its writer's GID.
    assert send_both(1.0) == payload
    # Bound to the reader's own participant: the other's comes empty, still with its GID.
    hot_path.take_only_from(subscription, participant(gids['mine']))
    got = send_both(2.0)
    assert got == {'mine': payload['mine'], 'theirs': b''}
    hot_path.take_only_from(subscription, None)
    assert send_both(3.0) == payload


def test_messages_pushed_out_of_the_readers_history_are_counted_lost_by_writer(nodes):
    """A burst deeper than a KEEP_LAST reader's history: DDS keeps the newest and raises no
    event for the rest; the gaps in each writer's sequence numbers count them."""
    reader, mine, theirs = nodes
    handed = []
    subscription = hot_path.create_hot_subscription(
        reader, Float64MultiArray, 'burst', lambda data, gid: handed.append(gid),
        QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE), with_writer=True)
    writer_qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    publishers = {node.get_name(): node.create_publisher(Float64MultiArray, 'burst', writer_qos)
                  for node in (mine, theirs)}
    gids = wait_matched(reader, '/burst', publishers.values())
    message = Float64MultiArray(data=[1.0])

    def burst(name: str, count: int):
        for _ in range(count):
            publishers[name].publish(message)
        assert publishers[name].wait_for_all_acked(rclpy.duration.Duration(seconds=10))
        while hot_path.drain(subscription):
            pass
        return len(handed)

    assert burst('mine', 1) == 1                       # the first message: nothing before it
    assert burst('theirs', 1) == 2
    assert burst('mine', 300) == 12                    # the newest 10 of 300 taken
    assert burst('theirs', 50) == 22
    assert hot_path.lost_messages(subscription, participant(gids['mine'])) == (290, 40)
    assert hot_path.lost_messages(subscription, participant(gids['theirs'])) == (40, 290)


# A publisher process of its own (its own participant): ``PUBLISHER N`` sends, every 5 ms, an
# N-value message and then a one-value one, until killed.
PUBLISHER = """
import sys, time
import rclpy
from std_msgs.msg import Float64MultiArray
from rl_msgs_py import contract
rclpy.init()
node = rclpy.create_node('publisher')
pub = node.create_publisher(Float64MultiArray, 'flood', contract.STREAM_QOS)
first, second = (Float64MultiArray(data=[1.0] * n) for n in (int(sys.argv[1]), 1))
while True:
    pub.publish(first)
    pub.publish(second)
    time.sleep(0.005)
"""
LIMIT = 1000         # bytes: a one-value message is within, a 10,000-value one is not


def flooded(reader, spared=None, seconds: float = 3.0):
    """Drains a ``max_bytes`` subscription while a flooder (10,000-value messages beside valid
    ones) and an honest publisher (valid ones only) publish, each a process; returns
    (arrivals as (time, participant, length), flooder's participant, honest one's)."""
    arrivals = []
    subscription = hot_path.create_hot_subscription(
        reader, Float64MultiArray, 'flood',
        lambda data, gid: arrivals.append((time.monotonic(), participant(gid), len(data))),
        contract.STREAM_QOS, with_writer=True, max_bytes=LIMIT)
    if spared is not None:
        hot_path.spare_participants(reader, spared)
    procs = [subprocess.Popen([sys.executable, '-c', PUBLISHER, str(n)]) for n in (10_000, 1)]
    try:
        deadline = time.monotonic() + 30
        while subscription.get_publisher_count() < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            hot_path.drain(subscription)
            time.sleep(0.002)
    finally:
        for proc in procs:
            proc.kill()
            proc.wait()
    flooder = next(p for _, p, length in arrivals if length == 0)
    honest = next(p for _, p, _ in arrivals if p != flooder)
    return arrivals, flooder, honest


def test_a_participant_flooding_oversized_messages_is_ignored_by_dds(nodes):
    """After IGNORE_OVERSIZED_AFTER messages longer than max_bytes, DDS drops everything the
    flooder sends, its valid messages too; another participant's still come."""
    reader, _, _ = nodes
    arrivals, flooder, honest = flooded(reader)
    assert hot_path.ignored_participants(reader) == 1
    assert list(dds_participant(reader).ignored) == [flooder]
    refused = [t for t, p, length in arrivals if p == flooder and length == 0]
    assert len(refused) >= IGNORE_OVERSIZED_AFTER
    # Once what was queued is taken (a grace of half a second), nothing more of the flooder's.
    quiet = refused[IGNORE_OVERSIZED_AFTER - 1] + 0.5
    assert quiet < arrivals[-1][0] - 1.0, 'the run ended too soon after the ignore'
    assert not [t for t, p, _ in arrivals if p == flooder and t > quiet]
    assert len([t for t, p, _ in arrivals if p == honest and t > quiet]) > 50


def test_a_spared_participant_is_never_ignored(nodes):
    """The node's rule for who takes part in its run wins: refused message by message."""
    reader, _, _ = nodes
    arrivals, flooder, _ = flooded(reader, spared=lambda prefix: True)
    assert hot_path.ignored_participants(reader) == 0
    assert len([1 for _, p, length in arrivals if p == flooder and length == 0]) \
        > 5 * IGNORE_OVERSIZED_AFTER
