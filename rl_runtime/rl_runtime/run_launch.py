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
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

from rl_msgs_py import contract
from rl_runtime.launching import Launch, NodeProcess
from rl_runtime.monitor import RunMonitor

ENV_STATUS, AGENT_STATUS = 'env_node: action input', 'agent_node: env input'
# The (package, executable) of the nodes a run starts (the launch file starts the same).
ENV_NODE = ('rl_env_node', 'env_node')
AGENT_NODE = ('rl_agent_node', 'agent_node')
RUN_NODES = (ENV_NODE, AGENT_NODE)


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
                      parameters={**run.env_parameters, 'start': 'on_reset'})
    agent = launch.node(*AGENT_NODE, namespace=run.namespace, params_file=run.params_file,
                        parameters=run.agent_parameters)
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
