"""Starting a run of env node + agent node (+ a recorder) so that nothing of it is lost.

The episodes begin only once every reader of the run is matched in both directions: the env
node is started with ``start: on_reset`` and its ``reset`` service is called when

* the agent follows the env (its diagnostics: ``following``),
* a recorder, if any, has matched every topic it records (its ready file),
* the env's state and reward writers and the agent's action writer have matched as many
  readers as the graph shows for their topics (their diagnostics: ``matched_*``): discovery is
  asymmetric, and a writer that has not matched a reader yet sends it nothing.

So a recording holds the run from its first step, every time.
"""
from __future__ import annotations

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


def start_run(launch: Launch, monitor: RunMonitor, namespace: str, *,
              params_file: str | None = None, env_parameters: dict | None = None,
              agent_parameters: dict | None = None, recorder_ready=None,
              recorder_command: list[str] | None = None, recorder_options: dict | None = None,
              timeout: float = 60.0, start: bool = True) -> tuple[NodeProcess, NodeProcess]:
    """Starts (the recorder,) the env node and the agent node in ``namespace`` and, with
    ``start``, the episodes once everything is matched. ``recorder_ready(topics, nodes=())``
    says whether the recorder has matched those topics and recorded those nodes' parameters
    (``rl_bag.launch.Recording.matched``). ``recorder_options`` go to :meth:`Launch.start`:
    with ``may_end`` the run goes on without a recorder that ended with such a code."""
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
                      parameters={**(env_parameters or {}), 'start': 'on_reset'})
    agent = launch.node(*AGENT_NODE, namespace=namespace, params_file=params_file,
                        parameters=agent_parameters)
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
