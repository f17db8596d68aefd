"""A Q-learning agent for our env node, written from rl_msgs_py/README.md alone.

Only rclpy, std_msgs and numpy: no code of this project. The part between the two ``recipe``
lines is the contract's recipe, word for word (a test checks it). Run it beside an env node:

    scripts/ros2 run rl_env_node env_node --ros-args -r __ns:=/lab1
    scripts/ros_env.sh python examples/minimal_agent.py --ros-args -r __ns:=/lab1
"""
import json
import sys

import numpy as np
import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray, String

# --- recipe (rl_msgs_py/README.md, "Writing your own agent") ---
from std_msgs.msg import Int64MultiArray, MultiArrayDimension


def rows(msg):
    """(header, rows) of a batched message, each a list of floats."""
    h, r, f = msg.layout.data_offset, msg.layout.dim[0].size, msg.layout.dim[1].size
    data = list(msg.data)
    return data[:h], [data[h + j * f:h + (j + 1) * f] for j in range(r)]


def action_message(run_id, batch, agent_id, answers):
    """One action message: header (run_id, batch, agent_id), one row per answer."""
    msg = Int64MultiArray()
    msg.layout.dim = [
        MultiArrayDimension(label='env', size=len(answers), stride=4 * len(answers)),
        MultiArrayDimension(label='env_index,episode_id,step_id,action', size=4, stride=4)]
    msg.layout.data_offset = 3
    msg.data = [int(run_id), int(batch), int(agent_id)] + [int(v) for a in answers for v in a]
    return msg


class Recipe:
    """One env run in lock-step: what to learn and what to answer. choose(observation) ->
    action; learn(observation, action, reward, next_observation, terminated, truncated)."""

    def __init__(self, choose, learn):
        self.choose, self.learn = choose, learn
        self.run_id = None
        self.rewards = {}   # (env, episode, step) -> (reward, terminated, truncated)
        self.last = {}      # env -> (episode, step, observation, action): my last answer
        self.held = []      # (header, rows) of state messages waiting for their rewards

    def on_description(self, description):
        if self.run_id is None:     # the first run; when to take another: "Binding" below
            self.run_id = description['run_id']

    def on_reward(self, header, rows):
        """[(header, answers)] of the held state messages these rewards complete."""
        if self.run_id is None or header[0] != self.run_id:
            return []
        for i, e, k, r, term, trunc in rows:
            self.rewards[int(i), int(e), int(k)] = (r, term == 1, trunc == 1)
        held, self.held = self.held, []
        return [(h, a) for h, a in ((h, self.on_state(h, m)) for h, m in held) if a]

    def on_state(self, header, rows):
        """The answers (env, episode, step, action) to a state message; [] while it waits."""
        if self.run_id is None or header[0] != self.run_id:
            return []
        steps = [(int(i), int(e), int(k), obs) for i, e, k, *obs in rows]
        if any(k > 0 and (i, e, k) not in self.rewards for i, e, k, _ in steps):
            self.held.append((header, rows))          # rule 2: hold it whole, as it came
            return []
        answers = []
        for i, e, k, obs in steps:
            last = self.last.get(i)
            if k > 0:
                r, term, trunc = self.rewards.pop((i, e, k))
                if last is not None and last[:2] == (e, k - 1):     # rule 1: by ids
                    self.learn(last[2], last[3], r, obs, term, trunc)
                if term or trunc:
                    self.last[i] = (e, k, obs, None)  # learned; never answered
                    continue
            if last is not None and last[:2] == (e, k):             # rule 3: a republish
                answers.append((i, e, k, last[3]))
            else:
                action = self.choose(obs)
                self.last[i] = (e, k, obs, action)
                answers.append((i, e, k, action))
        return answers


# --- /recipe ---

STREAM = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
ALPHA, GAMMA, EPSILON_DECAY = 0.1, 0.99, 0.998


class QLearner:
    """Tabular Q-learning with decaying epsilon-greedy exploration (ties broken at random)."""

    def __init__(self, n_states, n_actions, rng):
        self.q, self.rng, self.epsilon = np.zeros((n_states, n_actions)), rng, 1.0

    def choose(self, observation):
        values = self.q[int(observation[0])]
        if self.rng.random() < self.epsilon:
            return int(self.rng.integers(len(values)))
        return int(self.rng.choice(np.flatnonzero(values == values.max())))

    def learn(self, observation, action, reward, next_observation, terminated, truncated):
        s, s2 = int(observation[0]), int(next_observation[0])
        target = reward + (0.0 if terminated else GAMMA * self.q[s2].max())
        self.q[s, action] += ALPHA * (target - self.q[s, action])
        if terminated or truncated:
            self.epsilon = max(0.01, self.epsilon * EPSILON_DECAY)


class MinimalAgent(Node):
    def __init__(self):
        super().__init__('minimal_agent')
        self.rng = np.random.default_rng(12345)
        self.agent_id = int(self.rng.integers(2**52))    # random once per process
        self.recipe = None
        self.action_pub = self.create_publisher(Int64MultiArray, 'action', STREAM)
        self.create_subscription(String, 'description', self.on_description, LATCHED)
        self.create_subscription(Float64MultiArray, 'reward', self.on_reward, STREAM)
        self.create_subscription(Float64MultiArray, 'state', self.on_state, STREAM)

    def on_description(self, msg):
        description = json.loads(msg.data)
        # v3 rows of Discrete spaces are v2 rows (v3 adds other spaces and a run id on
        # `model`, which this agent does not read).
        discrete = all(description.get(k, {}).get('type') == 'Discrete'
                       for k in ('observation_space', 'action_space'))
        if description.get('contract_version') not in (2, 3) or not discrete:
            self.get_logger().error(f'{description.get("env_id")}: contract_version '
                                    f'{description.get("contract_version")}, '
                                    f'{description.get("observation_space")} observations: '
                                    f'this agent learns Discrete spaces of 2 and 3',
                                    once=True)
        elif self.recipe is None:
            learner = QLearner(description['observation_space']['n'],
                               description['action_space']['n'], self.rng)
            self.recipe = Recipe(learner.choose, learner.learn)
            self.recipe.on_description(description)

    def on_reward(self, msg):
        if self.recipe is not None:
            for header, answers in self.recipe.on_reward(*rows(msg)):
                self.answer(header, answers)

    def on_state(self, msg):
        if self.recipe is not None:
            header, state_rows = rows(msg)
            self.answer(header, self.recipe.on_state(header, state_rows))

    def answer(self, header, answers):
        if answers:
            self.action_pub.publish(action_message(header[0], header[1], self.agent_id,
                                                   answers))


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
