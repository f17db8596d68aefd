"""A Q-learning agent for our env node, written from rl_msgs_py/README.md alone.

Only rclpy, std_msgs and numpy: no code of this project. Run it beside an env node:

    scripts/ros2 run rl_env_node env_node --ros-args -r __ns:=/lab1
    scripts/ros_env.sh python examples/minimal_agent.py --ros-args -r __ns:=/lab1
"""
import json
import sys

import numpy as np
import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray, Int64MultiArray, MultiArrayDimension, String

STREAM = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
ALPHA, GAMMA, EPSILON_DECAY = 0.1, 0.99, 0.998


def rows(msg):
    """(header values, rows) of a batched message (README: 'The batched layout')."""
    h, n, f = msg.layout.data_offset, msg.layout.dim[0].size, msg.layout.dim[1].size
    return list(msg.data[:h]), np.asarray(msg.data[h:]).reshape(n, f)


class MinimalAgent(Node):
    def __init__(self):
        super().__init__('minimal_agent')
        self.rng = np.random.default_rng(12345)
        self.agent_id = int(self.rng.integers(2**52))
        self.run_id, self.q, self.epsilon = None, None, 1.0
        self.rewards, self.held = {}, []        # (env, episode, step) -> (r, term, trunc)
        self.answered = {}                       # env -> (episode, step, state, action)
        self.learned = {}                        # env -> (episode, step) last learned
        self.action_pub = self.create_publisher(Int64MultiArray, 'action', STREAM)
        self.create_subscription(String, 'description', self.on_description, LATCHED)
        self.create_subscription(Float64MultiArray, 'reward', self.on_reward, STREAM)
        self.create_subscription(Float64MultiArray, 'state', self.on_state, STREAM)

    def on_description(self, msg):
        d = json.loads(msg.data)
        if d.get('contract_version') != 2:      # v3: spaces this agent cannot learn
            self.get_logger().error(f'{d.get("env_id")}: contract_version '
                                    f'{d.get("contract_version")}, this agent speaks 2')
        elif d['run_id'] != self.run_id:
            self.run_id = d['run_id']           # a new env run: forget the old one
            self.rewards.clear(), self.answered.clear(), self.learned.clear()
            if self.q is None:
                self.q = np.zeros((d['observation_space']['n'], d['action_space']['n']))

    def on_reward(self, msg):
        header, data = rows(msg)
        if header[0] != self.run_id:
            return
        for i, e, k, r, term, trunc in data:
            self.rewards[(int(i), int(e), int(k))] = (r, term == 1, trunc == 1)
        held, self.held = self.held, []
        for message in held:                     # states that were waiting for these
            self.on_state(message)

    def on_state(self, msg):
        header, data = rows(msg)
        if self.q is None or header[0] != self.run_id:
            return
        if any(k > 0 and (int(i), int(e), int(k)) not in self.rewards for i, e, k, _ in data):
            self.held.append(msg)                # a state overtook its reward: wait for it
            return
        answers = []
        for i, e, k, s in data.astype(int):
            key, prev = (i, e, k), self.answered.get(i)
            if k > 0:
                r, term, trunc = self.rewards.pop(key, None) or (0.0, False, False)
                if prev and prev[:2] == (e, k - 1) and self.learned.get(i) != (e, k):
                    target = r + (0.0 if term else GAMMA * self.q[s].max())
                    self.q[prev[2], prev[3]] += ALPHA * (target - self.q[prev[2], prev[3]])
                    self.learned[i] = (e, k)
                    if term or trunc:            # an episode ended (once, not per copy)
                        self.epsilon = max(0.01, self.epsilon * EPSILON_DECAY)
                if term or trunc:                # learn the final row, never answer it
                    continue
            if prev and prev[:2] == (e, k):      # a republish: the same answer again
                answers.append((i, e, k, prev[3]))
                continue
            best = np.flatnonzero(self.q[s] == self.q[s].max())
            a = int(self.rng.integers(self.q.shape[1])) if self.rng.random() < self.epsilon \
                else int(self.rng.choice(best))
            self.answered[i] = (e, k, s, a)
            answers.append((i, e, k, a))
        if answers:
            out = Int64MultiArray()
            out.layout.dim = [
                MultiArrayDimension(label='env', size=len(answers), stride=4 * len(answers)),
                MultiArrayDimension(label='env_index,episode_id,step_id,action', size=4,
                                    stride=4)]
            out.layout.data_offset = 3
            out.data = [int(self.run_id), int(header[1]), self.agent_id] + \
                [int(v) for row in answers for v in row]
            self.action_pub.publish(out)


def main():
    rclpy.init(args=sys.argv)
    node = MinimalAgent()
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
