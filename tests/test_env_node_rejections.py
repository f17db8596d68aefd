"""The env node steps only on a valid action for the current step; everything else is
rejected by reason and counted (driven in-process, message by message, through the bytes the
node takes off the wire)."""
import time

import pytest
import rclpy
from rclpy.serialization import serialize_message
from std_msgs.msg import Int64MultiArray

from rl_env_node.env_node import EnvNode
from rl_msgs_py import codec, contract
from rl_runtime import hot_path


@pytest.fixture
def env_node(ros_domain):
    rclpy.init(args=['--ros-args', '-p', 'num_envs:=2', '-p', 'is_slippery:=false'])
    node = EnvNode()
    node.publish(node.server.start())
    yield node
    node.destroy_node()
    rclpy.try_shutdown()


def act(node, env_index, episode, step, action, run_id=None):
    node.on_action(codec.encode_action_raw(codec.make_action_batch(
        [env_index], episode, step, [action], node.run_id if run_id is None else run_id)))


def test_each_kind_of_bad_action_is_counted_and_only_valid_ones_step(env_node):
    c, s = env_node.server.counters, env_node.server
    act(env_node, 0, 0, 0, 2)                    # valid: RIGHT
    assert c['accepted'] == 1 and s.step_id[0] == 1
    act(env_node, 0, 0, 0, 2)                    # the same action again
    assert c['rejected_duplicate'] == 1
    act(env_node, 0, 0, 5, 1)                    # a step that is not the current one
    act(env_node, 0, 7, 1, 1)                    # another episode
    assert c['rejected_stale'] == 2
    act(env_node, 0, 0, 1, 4)                    # no action 4 in Discrete(4)
    act(env_node, 2, 0, 0, 1)                    # no env 2 in a node of two
    assert c['rejected_out_of_range'] == 2
    env_node.on_action(serialize_message(Int64MultiArray(data=[1, 2, 3])))
    assert c['rejected_malformed'] == 1
    act(env_node, 0, 0, 1, 2, run_id=env_node.run_id + 1)   # another env run's action
    assert c['rejected_foreign'] == 1
    assert s.step_id.tolist() == [1, 0]
    act(env_node, 0, 0, 1, 2)                    # valid again: the node kept serving
    act(env_node, 1, 0, 0, 1)                    # and the other env steps independently
    assert c['accepted'] == 3
    assert s.step_id.tolist() == [2, 1]


def test_a_batch_steps_every_valid_row_and_rejects_the_rest(env_node):
    env_node.on_action(codec.encode_action_raw(codec.make_action_batch(
        [1, 1], [0, 0], [0, 0], [1, 1], env_node.run_id)))      # env 1 answered twice
    assert env_node.server.counters['accepted'] == 1
    assert env_node.server.counters['rejected_duplicate'] == 1
    env_node.on_action(codec.encode_action_raw(codec.make_action_batch(
        [0, 1], [0, 0], [0, 1], [1, 9], env_node.run_id)))      # env 1: no action 9
    assert env_node.server.counters['accepted'] == 2
    assert env_node.server.counters['rejected_out_of_range'] == 1


def test_an_oversized_message_is_rejected_whole_before_any_row(env_node):
    env_node.on_action(codec.encode_action_raw(codec.make_action_batch(
        list(range(50_000)), 0, 0, 1, env_node.run_id)))
    assert env_node.server.counters['rejected_malformed'] == 1
    assert env_node.server.counters['accepted'] == 0


def test_an_oversized_message_off_the_wire_is_refused_before_it_is_copied(env_node):
    """Through DDS: the hot path hands the node b'' for a message longer than any action
    message of num_envs rows (no 1.6 MB bytes object per flooded message), and the next valid
    one as it came."""
    sender = rclpy.create_node('sender')
    try:
        pub = sender.create_publisher(Int64MultiArray, contract.TOPIC_ACTION,
                                      contract.STREAM_QOS)
        deadline = time.monotonic() + 20
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        handed = []
        on_action = env_node.action_sub.callback
        env_node.action_sub.callback = lambda data, writer: (handed.append(len(data)),
                                                               on_action(data, writer))
        oversized = codec.encode_action_raw(codec.make_action_batch(
            list(range(50_000)), 0, 0, 1, env_node.run_id))
        valid = codec.encode_action_raw(codec.make_action_batch([0], 0, 0, [2], env_node.run_id))
        pub.publish(oversized)
        pub.publish(valid)
        while len(handed) < 2 and time.monotonic() < deadline:
            hot_path.drain(env_node.action_sub)
            time.sleep(0.01)
        assert handed == [0, len(valid)]
        assert env_node.server.counters['rejected_malformed'] == 1
        assert env_node.server.counters['accepted'] == 1
    finally:
        sender.destroy_node()


def test_episode_end_resets_with_a_new_episode_id(env_node):
    # Deterministic 4x4: DOWN, DOWN, RIGHT, DOWN, RIGHT, RIGHT reaches the goal.
    for k, a in enumerate([1, 1, 2, 1, 2, 2]):
        act(env_node, 0, 0, k, a)
    s = env_node.server
    assert (s.episode_id[0], s.step_id[0]) == (1, 0)
    assert s.counters['episodes'] == 1
