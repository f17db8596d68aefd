"""The env and agent nodes as managed nodes, driven through their lifecycle services with
`scripts/ros2 lifecycle`: a seeded run whose env, then agent, is deactivated mid-training and
activated again learns exactly the Q-table of a run never paused; each transition is published
on ~/transition_event; cleanup and configure rebuild the env with a parameter that a plain node
could only take at start (the agent follows its new run; on another map, once it is rebuilt
too); a run's launcher brings both up and down through those services, as
ros2 launch drives a LifecycleNode."""
from __future__ import annotations

import subprocess
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.msg import Transition, TransitionEvent
from lifecycle_msgs.srv import ChangeState
from rclpy.time import Time
from ros_harness import TRAINING_PARAMS, in_process_q_table

from rl_msgs_py import codec, contract
from rl_runtime.launching import resolve_executable
from rl_runtime.run_launch import RunDescription, start_run

SEED, EPISODES = 5, 300
ENV, AGENT = '/lc/env_node', '/lc/agent_node'


def tool(env, name, *args) -> tuple[int, str, str]:
    result = subprocess.run([resolve_executable('rl_tools', name), *args], env=env,
                            capture_output=True, text=True, timeout=120)
    return result.returncode, result.stdout, result.stderr


def lifecycle_client(monitor, node):
    client = monitor.create_client(ChangeState, f'{node}/change_state')
    assert monitor.spin_until(lambda: client.service_is_ready(), 60), node
    return client


def change_state(monitor, client, transition: int) -> None:
    """Through the node's own service, at once (the tool would first wait out discovery,
    while the run goes on)."""
    reply = client.call_async(ChangeState.Request(transition=Transition(id=transition)))
    assert monitor.spin_until(reply.done, 30) and reply.result().success, transition


def steps_while_paused(monitor, env_steps) -> bool:
    """Whether the env's step count stood still over its next two diagnostics, both sent
    after this call (the env steps only when both nodes are active)."""
    since = time.time()
    assert monitor.spin_until(lambda: sum(t > since for t, _ in env_steps) >= 2, 60)
    counts = {steps for t, steps in env_steps if t > since}
    return len(counts) == 1


def test_env_and_agent_paused_and_resumed_are_the_run_never_paused(run_harness):
    env = run_harness.env
    run_harness.start_env(namespace='/lc', parameters={'seed': SEED})
    # The agent waits unconfigured, so that the run starts when the test can pause it at once.
    run_harness.start_agent(namespace='/lc', parameters={
        'seed': SEED, 'train_episodes': EPISODES, 'q_table_every': 0, 'autostart': False,
        **TRAINING_PARAMS})
    monitor = run_harness.monitor('/lc')
    env_lifecycle, agent_lifecycle = (lifecycle_client(monitor, n) for n in (ENV, AGENT))
    events = []
    env_steps = []   # (when the env sent its diagnostics, its step count then)
    monitor.create_subscription(DiagnosticArray, '/lc/diagnostics', lambda msg: env_steps.extend(
        (Time.from_msg(msg.header.stamp).nanoseconds * 1e-9, values['steps'])
        for name, values in codec.decode_diagnostics(msg).items()
        if name == f'{ENV}: action input'), contract.MONITOR_QOS)
    transitions = monitor.create_subscription(
        TransitionEvent, f'{ENV}/transition_event',
        lambda e: events.append((e.start_state.label, e.goal_state.label)), 10)
    assert monitor.spin_until(lambda: transitions.get_publisher_count() == 1, 60)
    change_state(monitor, agent_lifecycle, Transition.TRANSITION_CONFIGURE)
    change_state(monitor, agent_lifecycle, Transition.TRANSITION_ACTIVATE)
    assert monitor.spin_until(lambda: len(monitor.training_episodes()) >= 20, 120)

    change_state(monitor, env_lifecycle, Transition.TRANSITION_DEACTIVATE)
    assert tool(env, 'lifecycle', 'get', ENV)[:2] == (0, 'inactive [2]\n')
    assert steps_while_paused(monitor, env_steps) and len(monitor.episodes) < EPISODES
    # A parameter built into the node is refused while it is configured.
    code, _, refused = tool(env, 'param', 'set', ENV, 'map_name', '8x8')
    assert code == 1 and 'changes only while the node is unconfigured' in refused

    assert tool(env, 'lifecycle', 'set', ENV, 'activate')[:2] == (
        0, 'Transitioning successful\n')
    # The agent paused in turn (the env republishes what it waits for meanwhile).
    resumed = len(monitor.episodes)
    assert monitor.spin_until(lambda: len(monitor.episodes) >= resumed + 20, 120)
    change_state(monitor, agent_lifecycle, Transition.TRANSITION_DEACTIVATE)
    assert tool(env, 'lifecycle', 'get', AGENT)[:2] == (0, 'inactive [2]\n')
    code, _, refused = tool(env, 'param', 'set', AGENT, 'discount', '0.9')
    assert code == 1 and 'changes only while the node is unconfigured' in refused
    assert steps_while_paused(monitor, env_steps) and len(monitor.episodes) < EPISODES
    assert tool(env, 'lifecycle', 'set', AGENT, 'activate')[0] == 0

    assert monitor.spin_until(lambda: monitor.q_tables_received >= 1
                              and len(monitor.training_episodes()) >= EPISODES, 300)
    ids = [e['episode_id'] for e in monitor.training_episodes()[:EPISODES]]
    assert ids == list(range(EPISODES))     # every episode kept, none doubled
    assert np.array_equal(monitor.q_table, in_process_q_table(SEED, EPISODES))

    # Cleanup and configure with 2 envs: the agent follows the rebuilt env's new run as it is.
    rebuild(env, ENV, 'num_envs', '2')
    assert monitor.spin_until(lambda: monitor.description['num_envs'] == 2, 60)
    assert tool(env, 'lifecycle', 'set', ENV, 'activate')[0] == 0
    assert steps_go_on(monitor, env_steps)

    # Then with the 8x8 map: the agent cannot serve it with its 4x4 table until it is rebuilt.
    rebuild(env, ENV, 'map_name', '8x8')
    assert '- activate [3]\n\tStart: inactive\n\tGoal: activating\n' in tool(
        env, 'lifecycle', 'list', ENV)[1]
    assert monitor.spin_until(lambda: len(monitor.description['map']) == 8, 60)
    assert tool(env, 'lifecycle', 'set', ENV, 'activate')[0] == 0
    assert steps_while_paused(monitor, env_steps)
    rebuild(env, AGENT)
    assert tool(env, 'lifecycle', 'set', AGENT, 'activate')[0] == 0
    assert steps_go_on(monitor, env_steps)
    assert tool(env, 'lifecycle', 'nodes')[1] == f'{AGENT}\n{ENV}\n'

    autostart = [('unconfigured', 'configuring'), ('configuring', 'inactive'),
                 ('inactive', 'activating'), ('activating', 'active')]
    cycle = [('active', 'deactivating'), ('deactivating', 'inactive'),
             ('inactive', 'activating'), ('activating', 'active')]
    rebuilt = [('active', 'deactivating'), ('deactivating', 'inactive'),
               ('inactive', 'cleaningup'), ('cleaningup', 'unconfigured'),
               ('unconfigured', 'configuring'), ('configuring', 'inactive'),
               ('inactive', 'activating'), ('activating', 'active')]
    expected = autostart + cycle + rebuilt + rebuilt
    assert monitor.spin_until(lambda: events[-1:] == expected[-1:], 30), events
    # Volatile, as rcl publishes them: the first (autostart's, at the node's start) may go out
    # before the publisher has matched this reader; the later ones, long after, all arrive.
    assert len(events) >= len(expected) - 4 and events == expected[-len(events):], events


def rebuild(env, node, parameter=None, value=None) -> None:
    """Deactivates and cleans up ``node``, sets ``parameter`` then (one it is built from),
    and configures it again, all with `scripts/ros2`, as docs/tools.md shows."""
    for transition in ('deactivate', 'cleanup'):
        assert tool(env, 'lifecycle', 'set', node, transition)[:2] == (
            0, 'Transitioning successful\n'), (node, transition)
    assert tool(env, 'lifecycle', 'get', node)[1] == 'unconfigured [1]\n'
    if parameter is not None:
        assert tool(env, 'param', 'set', node, parameter, value)[:2] == (
            0, 'Set parameter successful\n')
        assert tool(env, 'lifecycle', 'list', node)[1].startswith(
            '- configure [1]\n\tStart: unconfigured\n\tGoal: configuring\n')
    assert tool(env, 'lifecycle', 'set', node, 'configure')[0] == 0, node


def steps_go_on(monitor, env_steps) -> bool:
    """Whether the env's step count grows over its diagnostics after this call."""
    since = time.time()
    assert monitor.spin_until(lambda: len({s for t, s in env_steps if t > since}) >= 3, 120)
    return True


def test_a_run_is_brought_up_and_down_through_the_lifecycle_services(run_harness):
    """start_run starts both nodes unconfigured (autostart off: a configure of a node that
    had configured itself would fail) and configures, then activates them; the launch's stop
    deactivates the agent, then the env, then shuts both down, before their signals."""
    monitor = run_harness.monitor('/lr')
    events = {'/lr/env_node': [], '/lr/agent_node': []}
    for name, seen in events.items():
        monitor.create_subscription(TransitionEvent, f'{name}/transition_event', lambda e, s=seen:
                                    s.append((e.start_state.label, e.goal_state.label,
                                              e.timestamp)), 10)
    start_run(run_harness.launch, monitor,
              RunDescription('/lr', {'seed': SEED}, {'seed': SEED, 'q_table_every': 0}))
    assert monitor.spin_until(lambda: len(monitor.episodes) >= 5, 60)
    codes = run_harness.launch.stop_all()
    assert codes == {'agent_node': 0, 'env_node': 0}

    up = [('unconfigured', 'configuring'), ('configuring', 'inactive'),
          ('inactive', 'activating'), ('activating', 'active')]
    down = [('active', 'deactivating'), ('deactivating', 'inactive'),
            ('inactive', 'shuttingdown'), ('shuttingdown', 'finalized')]
    assert monitor.spin_until(lambda: all(len(e) >= 4 for e in events.values()), 10), events
    for name, seen in events.items():
        # Volatile: the first may have gone out before the publisher matched this reader.
        labels = [e[:2] for e in seen]
        assert labels[-4:] == down and labels == (up + down)[-len(labels):], (name, seen)
    when = {(name, e[:2]): e[2] for name, seen in events.items() for e in seen}
    order = [('/lr/agent_node', down[0]), ('/lr/env_node', down[0]),
             ('/lr/agent_node', down[2]), ('/lr/env_node', down[2])]
    assert [when[k] for k in order] == sorted(when[k] for k in order)


def test_held_messages_are_bounded_counted_and_cleanup_destroys_the_build(ros_domain):
    """In process: while inactive the newest HELD_CALLS messages are kept (the rest counted,
    one WARN line), activate takes them in order, cleanup destroys what configure built."""
    import rclpy

    from rl_runtime import managed

    class Probe(managed.ManagedNode):
        def build(self):
            self.taken = []
            self.create_timer(60.0, lambda: None)

    rclpy.init()
    try:
        probe = Probe('held_probe')
        probe.start_lifecycle(autostart=True)
        take = probe.held_while_inactive(probe.taken.append)
        take(0)
        probe.trigger_deactivate()
        for i in range(1, managed.HELD_CALLS + 6):
            take(i)
        assert probe.taken == [0] and probe.held_dropped == 5
        probe.trigger_activate()
        assert probe.taken == [0, *range(6, managed.HELD_CALLS + 6)]
        assert len(list(probe.timers)) == 1
        probe.trigger_deactivate()
        probe.trigger_cleanup()
        assert probe.unconfigured() and not probe.configured()
        assert list(probe.timers) == []
        probe.destroy_node()
    finally:
        rclpy.try_shutdown()
