"""Two agents on one env: the env sees both (diagnostics `action_publishers`,
`agents_answering`, a WARN status and a log line), and with `exclusive_agent` it serves only
the first agent whose action it accepted, refusing the other's as foreign, even a rogue that
copies the agent's id into its actions."""
import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from fault_suite import (ENV_STATUS, exact_value, report, rogue_figure, rogue_hook,
                         stop_rogue, train)
from ros_harness import in_process_q_table

from rl_msgs_py import contract


def two_agents(run_harness, namespace, env_parameters):
    run_harness.start_env(namespace=namespace, parameters={'republish_period': 0.2,
                                                          **env_parameters})
    for seed, name in ((1, 'agent_a'), (2, 'agent_b')):
        run_harness.start_agent(namespace=namespace, parameters={'seed': seed},
                                extra_ros_args=('-r', f'__node:={name}'))
    monitor = run_harness.monitor(namespace)
    monitor.env_statuses = []       # the env's DiagnosticStatus messages (level, message)
    monitor.create_subscription(
        DiagnosticArray, contract.TOPIC_DIAGNOSTICS,
        lambda msg: monitor.env_statuses.extend(
            s for s in msg.status if s.name.endswith(ENV_STATUS)), contract.MONITOR_QOS)
    assert monitor.spin_until(lambda: monitor.counter(ENV_STATUS, 'action_publishers') == 2
                              and monitor.counter(ENV_STATUS, 'steps') > 500, 120), \
        monitor.status(ENV_STATUS)
    return monitor


def env_log(run_harness):
    return [p for p in run_harness.processes if p.name.startswith('env_node')][-1].log()


def test_a_second_agent_is_reported(run_harness):
    monitor = two_agents(run_harness, '/shared', {})
    assert monitor.spin_until(lambda: monitor.counter(ENV_STATUS, 'agents_answering') == 2, 30)
    last = monitor.env_statuses[-1]
    report('two_agents', action_publishers=monitor.counter(ENV_STATUS, 'action_publishers'),
           agents_answering=monitor.counter(ENV_STATUS, 'agents_answering'))
    assert last.level == DiagnosticStatus.WARN and '2 agents publish actions' in last.message
    assert 'agents publish actions to this env' in env_log(run_harness)


def test_an_exclusive_env_serves_one_agent(run_harness):
    monitor = two_agents(run_harness, '/exclusive', {'exclusive_agent': True})
    monitor.spin_until(lambda: False, 3.0)   # a few periods with both agents answering
    assert monitor.counter(ENV_STATUS, 'agents_answering') == 1
    foreign = monitor.counter(ENV_STATUS, 'rejected_foreign')
    report('exclusive_agent', action_publishers=monitor.counter(ENV_STATUS, 'action_publishers'),
           agents_answering=1, env_rejected_foreign=foreign)
    assert foreign > 100          # the second agent's actions, each refused
    assert 'agents publish actions to this env' in env_log(run_harness)


def test_an_exclusive_env_refuses_a_rogue_copying_the_agents_id(run_harness):
    """The issue's action injector answers every state at once with action 0 and the real
    agent's id: the env binds its agent by writer participant, so every injected action is
    another agent's, and the run is the undisturbed one."""
    seed = 17
    start_injector, rogue = rogue_hook(run_harness, '/injected', 'inject-actions',
                                       'injecting actions')
    # One env: every state message is one step, answered once by the agent and once by the
    # injector, so about half of the env's action messages are the injector's. The run is
    # compared with the undisturbed one, not with the optimum: a few thousand steps do.
    episodes = 400
    monitor, _ = train(run_harness, '/injected', seed, start_injector,
                       env_parameters={'exclusive_agent': True, 'num_envs': 1},
                       episodes=episodes)
    injected = rogue_figure(stop_rogue(rogue[0]), 'sent')
    foreign = monitor.counter(ENV_STATUS, 'rejected_foreign')
    q = monitor.q_table
    report('injected_actions', injected=injected, env_rejected_foreign=foreign,
           env_lost=monitor.counter(ENV_STATUS, 'lost'), exact_greedy=exact_value(q))
    assert injected > 1000 and foreign > injected // 2
    assert np.array_equal(q, in_process_q_table(seed, episodes))
