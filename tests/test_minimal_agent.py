"""The contract's own example agent (examples/minimal_agent.py: rclpy, std_msgs and numpy
only, written from rl_msgs_py/README.md) learns slippery FrozenLake against the env node."""
import os
import sys

import numpy as np
from std_msgs.msg import Float64MultiArray

from rl_msgs_py import codec, contract
from rl_runtime.hot_path import create_hot_subscription

EXAMPLE = os.path.join(os.path.dirname(__file__), '..', 'examples', 'minimal_agent.py')
# 16 envs in every message: the batched layout, and the same learning in a sixteenth of the
# round trips.
EPISODES, LAST, NUM_ENVS = 2500, 500, 16


def test_the_minimal_agent_learns_slippery_4x4(run_harness):
    ns = '/minimal'
    run_harness.start_env(namespace=ns, parameters={'seed': 3, 'num_envs': NUM_ENVS})
    agent = run_harness.launch.start('minimal_agent', [sys.executable, EXAMPLE, '--ros-args',
                                                       '-r', f'__ns:={ns}'])
    monitor = run_harness.monitor(ns)
    outcomes = []    # per finished episode: did it reach the goal?

    def on_reward(data):
        batch = codec.decode_reward(data)
        ended = batch.terminated | batch.truncated
        outcomes.extend((batch.reward[ended] > 0).tolist())
    create_hot_subscription(monitor, Float64MultiArray, contract.TOPIC_REWARD, on_reward,
                            contract.STREAM_QOS)
    assert monitor.spin_until(lambda: len(outcomes) >= EPISODES or agent.poll() is not None,
                              900), agent.log(2000)
    assert agent.poll() is None, agent.log(2000)
    rate = float(np.mean(outcomes[-LAST:]))
    print(f'minimal agent: success {rate:.3f} over its last {LAST} episodes '
          f'({len(outcomes)} episodes; optimum 0.744, epsilon about 0.01 by then)')
    assert rate >= 0.60
    assert monitor.counter('env_node: action input', 'rejected_malformed') == 0
