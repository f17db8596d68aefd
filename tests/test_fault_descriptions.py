"""Descriptions and models that used to kill the agent (issue 25, items 2, 4, 5), sent to a
live one by a second node that calls itself ``env_node`` in the run's namespace: each is
refused and counted, logged once per writer and kind, and the agent trains on. The same node
then latches a valid description of a run of its own while the real env is frozen for 3 s:
a stall is no reason to switch, and the agent stays with the env it follows. Last, a rogue
node floods descriptions that name itself, each with a new run id (the issue's rogue_flood):
each is refused, one line logged, and training goes on. And the user's release_env is obeyed."""
import json
import os
import signal

import rclpy
from rclpy.duration import Duration
from fault_suite import AGENT_STATUS, agent_parameters, start_rogue, stop_rogue, wait_log
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String
from std_srvs.srv import Trigger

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
BOX = {'observation_space': {'type': 'Box', 'shape': [3], 'dtype': 'float32', 'low': '-inf',
                             'high': 'inf'}, 'observation_size': 3,
       'run_id': 4343}


def model_bomb() -> Float64MultiArray:
    """A header of 10,000 states and no rows (a dense decode allocated two 10,000 x 1 x 10,000
    arrays for it before any check)."""
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=contract.MODEL_AXIS, size=0, stride=0),
                      MultiArrayDimension(label=','.join(contract.MODEL_FIELDS), size=6,
                                          stride=6)]
    msg.layout.data_offset = 3
    msg.data = [10000.0, 1.0, 0.0]
    return msg


def text(change) -> String:
    return String(data=json.dumps({**VALID, **change}))


def send(publisher, msg) -> None:
    """Published and acknowledged by every reader before the next: a latched writer keeps one
    message, and one not yet acknowledged would be replaced by the next unseen."""
    publisher.publish(msg)
    assert publisher.wait_for_all_acked(Duration(seconds=10))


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
        send(models, model_bomb())
        for change in UNDECODABLE:
            send(descriptions, text(change))
        send(descriptions, String(data='{oops'))
        send(descriptions, text(BOX))       # valid, from "env_node", but not servable
        assert monitor.spin_until(lambda: 'cannot be followed' in agent.log()
                                  or agent.poll() is not None, 30), agent.log()
        env = run_harness.start_env(namespace=NS, parameters={'seed': 3})
        assert monitor.spin_until(lambda: len(monitor.training_episodes()) >= 50, 120), \
            agent.log()
        # Trained: the same again, then the real env frozen while "env_node" offers a run.
        for change in UNDECODABLE:
            send(descriptions, text(change))
        os.kill(env.pid, signal.SIGSTOP)   # (the node's own process)
        try:
            send(descriptions, text({}))
            monitor.spin_until(lambda: False, 3.0)
        finally:
            os.kill(env.pid, signal.SIGCONT)
        done = len(monitor.episodes)
        assert monitor.spin_until(lambda: len(monitor.episodes) >= done + 50, 60), \
            agent.log()
        assert monitor.spin_until(
            lambda: monitor.counter(AGENT_STATUS, 'rejected_malformed')
            + monitor.counter(AGENT_STATUS, 'rejected_out_of_range') >= 10, 10), \
            {k: v for k, v in monitor.status(AGENT_STATUS).items() if 'rejected' in k}
        rogue = start_rogue(run_harness, NS, 'flood-descriptions')
        assert wait_log(rogue, 'rogue: flooding', monitor), rogue.log()
        foreign = monitor.counter(AGENT_STATUS, 'rejected_foreign')
        monitor.spin_until(lambda: False, 3.0)
        done = len(monitor.episodes)
        assert monitor.spin_until(lambda: len(monitor.episodes) >= done + 50, 60), \
            agent.log()
        stop_rogue(rogue)
        assert monitor.spin_until(
            lambda: monitor.counter(AGENT_STATUS, 'rejected_foreign') > foreign + 100, 10)
        # The user's word: leave the run followed. The only other run of "env_node" waits for
        # a model it never sends, so the env followed is still answered.
        release = monitor.create_client(Trigger, f'{NS}/agent_node/release_env')
        assert release.wait_for_service(timeout_sec=10)
        reply = release.call_async(Trigger.Request())
        assert monitor.spin_until(reply.done, 10)
        assert reply.result().success and 'will be followed' in reply.result().message
        done = len(monitor.episodes)
        assert monitor.spin_until(lambda: len(monitor.episodes) >= done + 20, 60), agent.log()
        assert monitor.spin_until(lambda: monitor.counter(AGENT_STATUS, 'env_releases') == 1, 5)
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
    assert log.count(f'does not show as {NS}/env_node') == 1, log   # the flood, once
    assert 'release_env called' in log and 'Traceback' not in log


def test_a_description_copier_does_not_lock_out_a_restarted_env(run_harness):
    """The issue's copier re-latches a copy of each new description (the same run id), the
    restarted env's too: refused by its writer, it costs the restarted env nothing."""
    ns = '/copied'
    env = run_harness.start_env(namespace=ns, parameters={'republish_period': 0.3})
    agent = run_harness.start_agent(namespace=ns)
    monitor = run_harness.monitor(ns)
    rogue = start_rogue(run_harness, ns, 'copy-descriptions')
    assert wait_log(rogue, 'rogue: copying', monitor), rogue.log()
    assert monitor.spin_until(lambda: len(monitor.training_episodes()) >= 30, 60)
    # refused as a copy, or as another node's once the graph names the rogue's
    assert monitor.spin_until(lambda: 'is a copy' in agent.log()
                              or f'does not show as {ns}/env_node' in agent.log(), 10), \
        agent.log()
    env.popen.send_signal(signal.SIGTERM)    # (SIGKILL: the same once its lease runs out)
    env.wait(10)
    run_harness.start_env(namespace=ns)
    assert monitor.spin_until(lambda: rogue.log().count('rogue: copied run') >= 2, 60), \
        rogue.log()                                     # the restarted env's run copied too
    assert monitor.spin_until(lambda: 'env restarted' in agent.log(), 60), agent.log()
    done = len(monitor.training_episodes())
    assert monitor.spin_until(lambda: len(monitor.training_episodes()) >= done + 20, 60)
    stop_rogue(rogue)
    assert agent.poll() is None and 'Traceback' not in agent.log()
