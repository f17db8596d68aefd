"""Starting a run of env node + agent node (+ a recorder) so that nothing of it is lost.

The episodes begin only once every reader of the run is matched in both directions: the env
node is started with ``start: on_reset`` and its ``reset`` service is called when

* the agent follows the env (its diagnostics: ``following``),
* a recorder, if any, has matched every topic it records (its ready file),
* the env's state and reward writers and the agent's action writer have matched as many
  readers as the graph shows for their topics (their diagnostics: ``matched_*``): discovery is
  asymmetric, and a writer that has not matched a reader yet sends it nothing.

So a recording holds the run from its first step, every time.

Both nodes are managed nodes (rl_runtime.managed) and are driven as ``ros2 launch`` drives a
``LifecycleNode`` (and Nav2's lifecycle manager a group of them): started with ``autostart``
off, configured, then activated through their ``~/change_state`` services; when the launch
stops, deactivated, then shut down through them, before their processes get the signal
(:class:`ManagedRun`).
"""
from __future__ import annotations

import time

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


def start_run(launch: Launch, monitor: RunMonitor, namespace: str, *,
              params_file: str | None = None, env_parameters: dict | None = None,
              agent_parameters: dict | None = None, recorder_ready=None,
              recorder_command: list[str] | None = None, recorder_options: dict | None = None,
              timeout: float = 60.0, start: bool = True) -> tuple[NodeProcess, NodeProcess]:
    """Starts (the recorder,) the env node and the agent node in ``namespace`` and, with
    ``start``, the episodes once everything is matched. ``recorder_ready(topics, nodes=())``
    says whether the recorder has matched those topics and recorded those nodes' parameters
    (``rl_bag.launch.Recording.matched``). ``recorder_options`` go to :meth:`Launch.start`:
    with ``may_end`` the run goes on without a recorder that ended with such a code.
    The nodes start unconfigured and are brought up through their lifecycle (ManagedRun);
    the launch brings them down when it stops."""
    if recorder_command is not None:
        recorder = launch.start('recorder', recorder_command, **(recorder_options or {}))
        if not monitor.spin_until(lambda: recorder_ready(()) or recorder.poll() is not None,
                                  timeout):
            raise RunStartError(f'the recorder did not get ready within {timeout:.0f} s')
        launch.check_alive()
        waited = recorder_ready

        def recorder_ready(topics, nodes=()) -> bool:   # a recorder gone waits for nothing
            return recorder.poll() is not None or waited(topics, nodes=nodes)
    env = launch.node(*ENV_NODE, namespace=namespace, params_file=params_file,
                      parameters={**(env_parameters or {}), 'start': 'on_reset',
                                  'autostart': False})
    agent = launch.node(*AGENT_NODE, namespace=namespace, params_file=params_file,
                        parameters={**(agent_parameters or {}), 'autostart': False})
    managed = ManagedRun(monitor, [(_absolute(monitor, ENV_NODE[1]), env),
                                   (_absolute(monitor, AGENT_NODE[1]), agent)])
    launch.before_stop(managed.bring_down)
    managed.bring_up(launch, timeout)
    if start:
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
