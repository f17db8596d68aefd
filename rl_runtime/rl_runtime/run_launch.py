"""Starting a run of env node + agent node (+ a recorder) so that nothing of it is lost.

The episodes begin only once every reader of the run is matched in both directions: the env
node is started with ``start: on_reset`` and its ``reset`` service is called when

* the agent follows the env (its diagnostics: ``following``),
* a recorder, if any, has matched every topic it records (its ready file),
* the env's state and reward writers and the agent's action writer have matched as many
  readers as the graph shows for their topics (their diagnostics: ``matched_*``): discovery is
  asymmetric, and a writer that has not matched a reader yet sends it nothing.

So a recording holds the run from its first step, every time. What a run is (namespace,
parameters, recording, what else must hold before its first step) is one
:class:`RunDescription`; whatever watches it is one :class:`~rl_runtime.monitor.RunMonitor`
with the topic handlers the caller needs.

Both nodes are managed nodes (rl_runtime.managed) and are driven as ``ros2 launch`` drives a
``LifecycleNode`` (and Nav2's lifecycle manager a group of them): started with ``autostart``
off, configured, then activated through their ``~/change_state`` services; when the launch
stops, deactivated, then shut down through them, before their processes get the signal
(:class:`ManagedRun`).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable

from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
from rclpy.exceptions import InvalidHandle

from rl_msgs_py import contract
from rl_runtime.launching import Launch, NodeProcess
from rl_runtime.monitor import RunMonitor

ENV_STATUS, AGENT_STATUS = 'env_node: action input', 'agent_node: env input'
# The (package, executable) of the nodes a run starts (the launch file starts the same).
ENV_NODE = ('rl_env_node', 'env_node')
AGENT_NODE = ('rl_agent_node', 'agent_node')
RUN_NODES = (ENV_NODE, AGENT_NODE)


# Seconds a stop gives the deactivate and shutdown transitions of all the run's nodes: a node
# that does not answer by then gets its signal all the same.
STOP_TRANSITIONS_WAIT = 5.0


class RunStartError(RuntimeError):
    pass


@dataclass(frozen=True)
class RunDescription:
    """One run of env node + agent node. ``recording``: an ``rl_bag.launch.Recording``,
    started first and matched before the first step; with ``on_recorder_end`` the run goes on
    without a recorder that ended with one of its ``may_end`` codes (and that is called).
    ``ready(monitor)``: what must hold too before the first step (say the monitor's handlers
    matched their writers: a volatile topic read too late loses its first rows); it may raise
    to refuse the run."""
    namespace: str
    env_parameters: dict = field(default_factory=dict)
    agent_parameters: dict = field(default_factory=dict)
    params_file: str | None = None
    recording: Any = None
    on_recorder_end: Callable | None = None
    ready: Callable[[RunMonitor], bool] | None = None


class ManagedRun:
    """The lifecycle of a run's managed nodes, driven from the launcher: :meth:`bring_up`
    configures every node, then activates every one, in start order; :meth:`bring_down`
    (registered with the launch, so it runs when the launch stops) deactivates every node
    still running, then shuts every one down, in reverse order."""

    def __init__(self, monitor: RunMonitor, nodes: list[tuple[str, NodeProcess]]):
        self.monitor = monitor
        self.nodes = [(name, process, monitor.create_client(ChangeState,
                                                           f'{name}/change_state'))
                      for name, process in nodes]

    def change(self, client, label: str, timeout: float) -> bool | None:
        """Whether the transition ``label`` succeeded; None if no answer came in time."""
        reply = client.call_async(ChangeState.Request(transition=Transition(label=label)))
        if not self.monitor.spin_until(reply.done, timeout):
            client.remove_pending_request(reply)
            return None
        return reply.result().success

    def bring_up(self, launch: Launch, timeout: float) -> None:
        """Raises RunStartError (NodeExited for a node that ended) if a transition fails."""
        deadline = time.monotonic() + timeout
        for label in ('configure', 'activate'):
            for name, process, client in self.nodes:
                if not self.monitor.spin_until(lambda: client.service_is_ready()
                                               or bool(launch.failed()),
                                               deadline - time.monotonic()):
                    raise RunStartError(f'{name}: no lifecycle service within {timeout:.0f} s')
                launch.check_alive()
                done = self.change(client, label, max(deadline - time.monotonic(), 0.0))
                if not done:
                    launch.check_alive()
                    raise RunStartError(
                        f'{name}: the {label} transition '
                        f'{"failed" if done is False else "was not answered in time"}; '
                        f'the end of its log:\n{process.log(2000)}')

    def bring_down(self) -> None:
        """Deactivate, then shutdown, of every node still running, within
        STOP_TRANSITIONS_WAIT in all; a node inactive already only shuts down. Nothing when
        the monitor is gone (the processes are signalled as plain nodes)."""
        deadline = time.monotonic() + STOP_TRANSITIONS_WAIT
        try:
            for label in ('deactivate', 'shutdown'):
                for name, process, client in reversed(self.nodes):
                    left = deadline - time.monotonic()
                    if process.poll() is None and client.service_is_ready() and left > 0:
                        self.change(client, label, left)
        except InvalidHandle:   # the monitor was destroyed before the launch stopped
            return


def start_run(launch: Launch, monitor: RunMonitor, run: RunDescription, *,
              timeout: float = 60.0, start: bool = True) -> tuple[NodeProcess, NodeProcess]:
    """Starts (the recorder,) the env node and the agent node of ``run`` and, with ``start``,
    the episodes once everything is matched and ``run.ready`` holds."""
    recorder_ready = None
    if run.recording is not None:
        options = {} if run.on_recorder_end is None else dict(
            may_end=run.recording.may_end, on_end=run.on_recorder_end)
        recorder = launch.start('recorder', run.recording.command(), **options)
        if not monitor.spin_until(lambda: run.recording.matched(())
                                  or recorder.poll() is not None, timeout):
            raise RunStartError(f'the recorder did not get ready within {timeout:.0f} s')
        launch.check_alive()

        def recorded(topics, nodes=()) -> bool:   # a recorder gone waits for nothing
            return recorder.poll() is not None or run.recording.matched(topics, nodes=nodes)
        recorder_ready = recorded
    env = launch.node(*ENV_NODE, namespace=run.namespace, params_file=run.params_file,
                      parameters={**run.env_parameters, 'start': 'on_reset',
                                  'autostart': False})
    agent = launch.node(*AGENT_NODE, namespace=run.namespace, params_file=run.params_file,
                        parameters={**run.agent_parameters, 'autostart': False})
    managed = ManagedRun(monitor, [(_absolute(monitor, ENV_NODE[1]), env),
                                   (_absolute(monitor, AGENT_NODE[1]), agent)])
    launch.before_stop(managed.bring_down)
    managed.bring_up(launch, timeout)
    if start:
        if run.ready is not None:
            def ready() -> bool:
                launch.check_alive()
                return run.ready(monitor)
            if not monitor.spin_until(ready, timeout):
                raise RunStartError(f'the run in {run.namespace} was not ready within '
                                    f'{timeout:.0f} s')
        wait_matched(launch, monitor, recorder_ready, timeout)
        monitor.reset_env(timeout=timeout)
    return env, agent


def _absolute(monitor: RunMonitor, topic: str) -> str:
    return contract.qualified(monitor.get_namespace(), topic)


def wait_matched(launch: Launch, monitor: RunMonitor, recorder_ready=None,
                 timeout: float = 60.0) -> None:
    """Spins until the env and agent (and recorder) of the monitor's namespace are matched
    with each other and with every reader; raises RunStartError (or NodeExited) if not."""
    recorded = (contract.TOPIC_STATE, contract.TOPIC_REWARD, contract.TOPIC_ACTION,
                contract.TOPIC_DESCRIPTION)
    # Their parameters too: a run shorter than the recorder's questions would lose them.
    recorded_nodes = (ENV_NODE[1], AGENT_NODE[1])

    def writers_matched() -> bool:
        env = monitor.status(ENV_STATUS)
        agent = monitor.status(AGENT_STATUS)
        if not env or not agent or agent.get('following', 0) < 1:
            return False
        graph = {t: monitor.count_subscribers(_absolute(monitor, t))
                 for t in (contract.TOPIC_STATE, contract.TOPIC_REWARD, contract.TOPIC_ACTION)}
        return (env.get('matched_state', 0) >= graph[contract.TOPIC_STATE] > 0
                and env.get('matched_reward', 0) >= graph[contract.TOPIC_REWARD] > 0
                and agent.get('matched_action', 0) >= graph[contract.TOPIC_ACTION] > 0)

    def ready() -> bool:
        launch.check_alive()
        return (recorder_ready is None or recorder_ready(recorded, nodes=recorded_nodes)) \
            and writers_matched()

    if not monitor.spin_until(ready, timeout):
        raise RunStartError(
            f'env and agent were not matched within {timeout:.0f} s (env diagnostics '
            f'{monitor.status(ENV_STATUS)}, agent diagnostics {monitor.status(AGENT_STATUS)})')
