"""The hot path's take with the writer's GID, through DDS between two participants (two ROS
contexts in this process): what the agent binds a run to, and how it refuses everybody else's
messages without copying them, and how it counts what the middleware dropped unseen
(rl_runtime.writer_ids)."""
import time

import pytest
import rclpy
from rclpy.context import Context
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64MultiArray

from rl_msgs_py import contract
from rl_runtime import hot_path
from rl_runtime.writer_ids import participant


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
