"""Descriptions and models that used to kill the agent (issue 25, items 2, 4, 5), sent to a
live one by a second node that calls itself ``env_node`` in the run's namespace: each is
refused and counted, logged once per writer and kind, and the agent trains on. The same node
then latches a valid description of a run of its own while the real env is frozen for 3 s:
a stall is no reason to switch, and the agent stays with the env it follows."""
import json
import os
import signal

import rclpy
from fault_suite import AGENT_STATUS, agent_parameters
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String

from rl_msgs_py import contract

NS = '/crash'
VALID = {
    'contract_version': contract.CONTRACT_VERSION, 'env_id': 'FrozenLake-v1',
    'run_id': 4242, 'node': f'{NS}/env_node', 'num_envs': 1, 'max_rows': 1,
    'observation_space': {'type': 'Discrete', 'n': 16},
    'action_space': {'type': 'Discrete', 'n': 4}, 'model': True,
    'parameters': {'max_episode_steps': 100}}
UNDECODABLE = [{'num_envs': -1}, {'num_envs': 10 ** 12}, {'observation_space': 'x'},
               {'run_id': None}]
BOX = {'observation_space': {'type': 'Box', 'shape': [3]}, 'observation_size': 3,
       'run_id': 4343}


def model_bomb() -> Float64MultiArray:
    """A header of 10,000 states and no rows (a dense decode allocated 1.6 GB for it)."""
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=contract.MODEL_AXIS, size=0, stride=0),
                      MultiArrayDimension(label=','.join(contract.MODEL_FIELDS), size=6,
                                          stride=6)]
    msg.layout.data_offset = 3
    msg.data = [10000.0, 1.0, 0.0]
    return msg


def text(change) -> String:
    return String(data=json.dumps({**VALID, **change}))


def test_bad_descriptions_a_model_bomb_and_a_stall_leave_the_agent_training(run_harness):
    monitor = run_harness.monitor(NS)
    fake = rclpy.create_node('env_node', namespace=NS)     # the test's participant
    descriptions = fake.create_publisher(String, contract.TOPIC_DESCRIPTION,
                                         contract.LATCHED_QOS)
    models = fake.create_publisher(Float64MultiArray, contract.TOPIC_MODEL, contract.LATCHED_QOS)
    try:
        # A stopping rule: the agent reads models too.
        agent = run_harness.start_agent(namespace=NS, parameters=agent_parameters(
            3, 0, stop_rule='converged'))
        # (the monitor's own description reader is one of them)
        assert monitor.spin_until(lambda: descriptions.get_subscription_count() >= 2
                                  and models.get_subscription_count() >= 1, 60), agent.log()
        models.publish(model_bomb())
        for change in UNDECODABLE:
            descriptions.publish(text(change))
        descriptions.publish(String(data='{oops'))
        descriptions.publish(text(BOX))       # valid, from "env_node", but not servable
        assert monitor.spin_until(lambda: 'cannot be followed' in agent.log()
                                  or agent.poll() is not None, 30), agent.log()
        env = run_harness.start_env(namespace=NS, parameters={'seed': 3})
        assert monitor.spin_until(lambda: len(monitor.training_episodes()) >= 50, 120), \
            agent.log()
        # Trained: the same again, then the real env frozen while "env_node" offers a run.
        for change in UNDECODABLE:
            descriptions.publish(text(change))
        os.kill(env.pid, signal.SIGSTOP)   # (the node's own process)
        try:
            descriptions.publish(text({}))
            monitor.spin_until(lambda: False, 3.0)
        finally:
            os.kill(env.pid, signal.SIGCONT)
        done = len(monitor.episodes)
        assert monitor.spin_until(lambda: len(monitor.episodes) >= done + 50, 60), \
            agent.log()
        assert monitor.spin_until(
            lambda: monitor.counter(AGENT_STATUS, 'rejected_malformed')
            + monitor.counter(AGENT_STATUS, 'rejected_out_of_range') >= 10, 10), \
            monitor.status(AGENT_STATUS)
    finally:
        fake.destroy_node()
    log = agent.log()
    assert agent.poll() is None and env.poll() is None, log
    assert 'env found' in log and 'env restarted' not in log
    # One line per writer and kind: malformed and out of range (descriptions and the model),
    # unfit (Box).
    assert log.count('unusable description') == 2, log
    assert log.count('cannot be followed') == 1 and 'Box' in log, log
    assert monitor.counter(AGENT_STATUS, 'rejected_foreign') >= 1   # the Box run
    assert 'Traceback' not in log
