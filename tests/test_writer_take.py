"""The hot path's take with the writer's GID, through DDS between two participants (two ROS
contexts in this process): what the agent binds a run to, and how it refuses everybody else's
messages without copying them (rl_runtime.writer_ids)."""
import time

import pytest
import rclpy
from rclpy.context import Context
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


def test_only_from_hands_other_participants_messages_over_empty(nodes):
    reader, mine, theirs = nodes
    handed = []
    subscription = hot_path.create_hot_subscription(
        reader, Float64MultiArray, 'state', lambda data, gid: handed.append((data, gid)),
        contract.STREAM_QOS, with_writer=True)
    publishers = [node.create_publisher(Float64MultiArray, 'state', contract.STREAM_QOS)
                  for node in (mine, theirs)]
    deadline = time.monotonic() + 20
    while (any(p.get_subscription_count() == 0 for p in publishers)
           or len(publisher_gids(reader, '/state')) < 2) and time.monotonic() < deadline:
        time.sleep(0.05)
    gids = publisher_gids(reader, '/state')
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
