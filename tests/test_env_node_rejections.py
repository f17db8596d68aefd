"""The env node steps only on a valid action for the current step; everything else is
rejected by reason and counted (driven in-process, message by message)."""
import pytest
import rclpy
from std_msgs.msg import Int64MultiArray

from rl_env_node.env_node import EnvNode
from rl_msgs_py import codec


@pytest.fixture
def env_node(ros_domain):
    rclpy.init(args=['--ros-args', '-p', 'num_envs:=2', '-p', 'is_slippery:=false'])
    node = EnvNode()
    node.start_episodes()
    yield node
    node.destroy_node()
    rclpy.try_shutdown()


def act(node, env_index, episode, step, action):
    node.on_action(codec.encode_action(codec.make_action_batch(
        [env_index], episode, step, [action])))


def test_each_kind_of_bad_action_is_counted_and_only_valid_ones_step(env_node):
    c = env_node.counters
    act(env_node, 0, 0, 0, 2)                    # valid: RIGHT
    assert c['accepted'] == 1 and env_node.slots[0].step_id == 1
    act(env_node, 0, 0, 0, 2)                    # the same action again
    assert c['rejected_duplicate'] == 1
    act(env_node, 0, 0, 5, 1)                    # a step that is not the current one
    act(env_node, 0, 7, 1, 1)                    # another episode
    assert c['rejected_stale'] == 2
    act(env_node, 0, 0, 1, 4)                    # no action 4 in Discrete(4)
    act(env_node, 2, 0, 0, 1)                    # no env 2 in a node of two
    assert c['rejected_out_of_range'] == 2
    env_node.on_action(Int64MultiArray(data=[1, 2, 3]))
    assert c['rejected_malformed'] == 1
    assert env_node.slots[0].step_id == 1 and env_node.slots[1].step_id == 0
    act(env_node, 0, 0, 1, 2)                    # valid again: the node kept serving
    act(env_node, 1, 0, 0, 1)                    # and the other env steps independently
    assert c['accepted'] == 3
    assert (env_node.slots[0].step_id, env_node.slots[1].step_id) == (2, 1)


def test_a_batch_steps_every_valid_row_and_rejects_the_rest(env_node):
    env_node.on_action(codec.encode_action(codec.make_action_batch(
        [0, 1, 1], [0, 0, 0], [0, 0, 0], [1, 1, 1])))
    assert env_node.counters['accepted'] == 2
    assert env_node.counters['rejected_duplicate'] == 1


def test_episode_end_resets_with_a_new_episode_id(env_node):
    # Deterministic 4x4: DOWN, DOWN, RIGHT, DOWN, RIGHT, RIGHT reaches the goal.
    for k, a in enumerate([1, 1, 2, 1, 2, 2]):
        act(env_node, 0, 0, k, a)
    slot = env_node.slots[0]
    assert (slot.episode_id, slot.step_id) == (1, 0)
    assert env_node.counters['episodes'] == 1
    assert env_node.slots[0].last_reward is None
