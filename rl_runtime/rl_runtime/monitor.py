"""A node that watches and steers a run from outside: what the demo and the tests use.

It listens to the agent's episode statistics and Q-table, the env's description and both nodes'
diagnostics, and it can switch the agent's mode (its ``set_parameters`` service) and restart the
env's episodes (its ``reset`` service), exactly as ``ros2 param set`` / ``ros2 service call``.

What else it follows is pluggable: ``handlers`` are objects with ``topic``, ``msg_type``,
``qos`` and ``on_message(data: bytes)``, each subscribed on the hot path (serialized bytes, all
that waits per wake-up); a message a handler cannot decode (ValueError) counts in ``rejected``.
:class:`RegretRows`, :class:`ActionRows` and :class:`ActionCounts` are the bandit runs'.

It takes each message with its writer and binds each node it reads to that node's participant
as the agent binds its env (``rl_runtime.node_binding``): statistics and Q-tables only from the
participant the graph shows as the agent node, the description only from the env node's, a
diagnostics status only from the node its name starts with. Anybody else's (a rogue's forged
episode statistics, a second process of the same name publishing diagnostics under the env's
status name) is refused, counted in ``refused`` and logged at WARN once per node.
"""
from __future__ import annotations

import time
from collections import deque

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.srv import SetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64MultiArray, Int64MultiArray, String
from std_srvs.srv import Trigger

from rl_msgs_py import codec, contract
from rl_runtime.hot_path import Spinner, create_hot_subscription
from rl_runtime.node_binding import STANDBY, NodeBinding, graph_of
from rl_runtime.writer_ids import participant

# Messages held while the graph does not show which node their writer is (rmw learns writers
# before their nodes), at most; the oldest beyond are refused.
MAX_HELD = 1024
# Seconds a message waits for the graph to name its writer: one that left before its node was
# announced (a rogue that stopped) is never named, and must not hold the others up.
MAX_HOLD_SECONDS = 5.0
# Seconds a look at a topic's writers in the graph is used for.
GRAPH_PERIOD = 0.05


class RunMonitor(Node):

    def __init__(self, namespace: str = '/', agent_node: str = 'agent_node',
                 env_node: str = 'env_node', name: str = 'run_monitor', handlers=()):
        super().__init__(name, namespace=namespace)
        self.episodes: list[dict] = []
        self.q_table = None
        self.q_tables_received = 0
        self.q_tables: list = []          # every snapshot received, in order
        self.description = None
        self.diagnostics: dict[str, dict[str, int]] = {}
        self.rejected = 0                 # messages that did not decode (see _on_stats)
        ns = self.get_namespace()
        self.agent_node = contract.qualified(ns, agent_node)
        self.env_node = contract.qualified(ns, env_node)
        self.bindings: dict[str, NodeBinding] = {}   # node full name -> its participant
        self.held: deque = deque()        # (topic, node, callback, data, writer, since): unnamed
        # (node, participant) -> (topic, callback, data) of a second process of the node,
        # waiting until the one followed has left the graph (a restarted agent: node_binding)
        self.standby: dict[tuple, deque] = {}
        self.graphs: dict = {}            # topic -> (when, its publishers' infos)
        # The statistics come at the rate episodes end (thousands a second with many envs):
        # taken as bytes on the hot path, all that waits at each wake-up.
        for msg_type, name, callback, qos in (
                (Float64MultiArray, contract.TOPIC_EPISODE_STATS, self._on_stats,
                 contract.STATS_QOS),
                (Float64MultiArray, contract.TOPIC_Q_TABLE, self._on_q_table,
                 contract.SNAPSHOT_QOS),
                (String, contract.TOPIC_DESCRIPTION, self._on_description, contract.LATCHED_QOS),
                (DiagnosticArray, contract.TOPIC_DIAGNOSTICS, self._on_diagnostics,
                 contract.MONITOR_QOS)):
            topic = self.resolve_topic_name(name)
            create_hot_subscription(
                self, msg_type, name, lambda data, writer, t=topic, c=callback:
                c(t, data, participant(writer)), qos, with_writer=True)
        self.handlers = tuple(handlers)
        self.handler_subscriptions = {
            h.topic: create_hot_subscription(self, h.msg_type, h.topic,
                                             lambda data, h=h: self._on_handled(h, data), h.qos)
            for h in self.handlers}
        self.executor_ = SingleThreadedExecutor(context=self.context)
        self.executor_.add_node(self)
        self.spinner = None                # made at the first spin (subscriptions may follow)
        self.subscription_count = 0
        self.agent_params = self.create_client(
            SetParameters, contract.qualified(contract.qualified(ns, agent_node), 'set_parameters'))
        self.env_reset = self.create_client(Trigger, contract.qualified(ns, contract.SERVICE_RESET))

    # Anybody on the domain can publish on these topics (a replayed bag, a rogue): a message
    # of another writer than the node's is refused (``refused``), one that does not decode is
    # counted in ``rejected`` and ignored, never raised.

    @property
    def refused(self) -> int:
        """Messages refused as another writer's than the node they claim to be."""
        return sum(b.refused for b in self.bindings.values())

    def _graph(self, topic: str, node: str):
        """The graph of ``topic``'s writers for ``node``, looked at most every GRAPH_PERIOD."""
        now = time.monotonic()
        looked = self.graphs.get(topic)
        if looked is None or now - looked[0] >= GRAPH_PERIOD:
            looked = self.graphs[topic] = (now, self.get_publishers_info_by_topic(topic))
        return graph_of(looked[1], node)

    def _taken(self, topic: str, node: str, callback, data: bytes, publisher) -> bool:
        """Whether a message on ``topic`` of ``publisher`` is node ``node``'s. One whose writer
        the graph does not know yet is held (and anything after it), then handed to
        ``callback(topic, data, publisher)`` again, in order."""
        binding = self.bindings.get(node)
        if binding is None:
            binding = self.bindings[node] = NodeBinding(node)
        if publisher is not None and publisher == binding.participant and not self.held:
            return True                     # the node's own writer: the hot path
        waiting = self.standby.get((node, publisher))
        verdict = STANDBY if waiting else binding.take(publisher, self._graph(topic, node))
        if verdict == STANDBY:
            waiting = self.standby.setdefault((node, publisher), deque())
            waiting.append((topic, callback, data))
            if len(waiting) > MAX_HELD:
                waiting.popleft()
                binding.refuse()
            return False
        if verdict is None or (verdict and self.held):
            self.held.append((topic, node, callback, data, publisher, time.monotonic()))
            if len(self.held) > MAX_HELD:
                _, oldest, *_ = self.held.popleft()
                self.bindings[oldest].refuse()
            if verdict:
                self._release_held()
            return False
        if not verdict and binding.refused == 1:
            self.get_logger().warn(f'{topic}: refusing messages of a participant '
                                   f'({publisher.hex()}) the graph does not show as {node}, '
                                   'or not as its first one (further refusals are only '
                                   'counted)')
        return verdict

    def _release_standby(self) -> None:
        """A waiting participant's messages, in order, once it is the node's followed one
        (the one followed before has left the graph); all refused once it has left too."""
        for (node, publisher), waiting in list(self.standby.items()):
            binding = self.bindings[node]
            verdict = binding.take(publisher, self._graph(waiting[0][0], node))
            if verdict == STANDBY:
                continue
            if verdict is None:        # it has left the graph: none of its messages is taken
                binding.refused += len(waiting)
                del self.standby[(node, publisher)]
                continue
            del self.standby[(node, publisher)]
            if verdict:
                for topic, callback, data in waiting:
                    callback(topic, data, publisher)
            else:
                binding.refused += len(waiting) - 1    # (take counted one)

    def _release_held(self) -> None:
        """The held messages whose writers the graph knows now, in order (the rest stay); one
        whose writer it has not named for MAX_HOLD_SECONDS is refused."""
        held, self.held = self.held, deque()
        now = time.monotonic()
        while held:
            topic, node, callback, data, publisher, since = item = held.popleft()
            verdict = None if self.held else \
                self.bindings[node].take(publisher, self._graph(topic, node))
            if verdict is None and not self.held and now - since > MAX_HOLD_SECONDS:
                self.bindings[node].refuse()
            elif verdict is None:
                self.held.append(item)
            elif verdict == STANDBY:
                self.standby.setdefault((node, publisher), deque()).append(
                    (topic, callback, data))
            elif verdict:
                callback(topic, data, publisher)     # (refused ones are counted by take)

    def _on_stats(self, topic, data, publisher):
        if not self._taken(topic, self.agent_node, self._on_stats, data, publisher):
            return
        try:
            self.episodes.extend(codec.decode_episode_stats(data))
        except ValueError:
            self.rejected += 1

    def _on_q_table(self, topic, data, publisher):
        if not self._taken(topic, self.agent_node, self._on_q_table, data, publisher):
            return
        try:
            q_table = codec.decode_q_table(data)
        except ValueError:
            self.rejected += 1
            return
        self.q_table = q_table
        self.q_tables.append(q_table)
        self.q_tables_received += 1

    def _on_description(self, topic, data, publisher):
        if not self._taken(topic, self.env_node, self._on_description, data, publisher):
            return
        try:
            self.description = codec.decode_description(deserialize_message(data, String))
        except Exception:  # noqa: BLE001 - whatever the bytes are, not a description
            self.rejected += 1

    def _on_handled(self, handler, data: bytes) -> None:
        try:
            handler.on_message(data)
        except ValueError:         # the contract's ContractError: not a message of the topic
            self.rejected += 1

    def _on_diagnostics(self, topic, data, publisher):
        try:
            statuses = codec.decode_diagnostics(deserialize_message(data, DiagnosticArray))
        except Exception:  # noqa: BLE001 - whatever the bytes are, not diagnostics
            self.rejected += 1
            return
        # A status is named '<node full name>: <what>': taken from that node's writer only.
        nodes = {name.split(':', 1)[0] for name in statuses}
        if len(nodes) != 1:
            self.rejected += 1
            return
        if self._taken(topic, nodes.pop(), self._on_diagnostics, data, publisher):
            self.diagnostics.update(statuses)

    # --- queries ----------------------------------------------------------------------------

    def handler(self, kind):
        """The first handler of class ``kind``, or None."""
        return next((h for h in self.handlers if isinstance(h, kind)), None)

    def matched_writers(self, topic: str) -> int:
        """Writers a handler's subscription to ``topic`` has matched (what it hears from)."""
        return self.handler_subscriptions[topic].get_publisher_count()

    def training_episodes(self) -> list[dict]:
        return [e for e in self.episodes if not e['evaluation']]

    def evaluation_episodes(self) -> list[dict]:
        return [e for e in self.episodes if e['evaluation']]

    def status(self, status_suffix: str) -> dict[str, int]:
        """The latest diagnostics values of the status whose name ends with the suffix
        (e.g. ``'env_node: action input'``), or {}."""
        for name, values in self.diagnostics.items():
            if name.endswith(status_suffix):
                return values
        return {}

    def counter(self, status_suffix: str, key: str) -> int:
        """A diagnostics counter of the status whose name ends with ``status_suffix``."""
        return self.status(status_suffix).get(key, 0)

    # --- steering ---------------------------------------------------------------------------

    def spin_until(self, predicate, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            self.spin_once(min(0.05, max(deadline - time.monotonic(), 0.0)))
        return bool(predicate())

    def destroy_node(self):
        self.executor_.remove_node(self)
        self.executor_.shutdown(timeout_sec=0)
        return super().destroy_node()

    def spin_once(self, timeout: float = 0.05) -> None:
        if self.held:
            self._release_held()
        if self.standby:
            self._release_standby()
        # (made again when a subscription or a client was added: every one of its
        # subscriptions is a hot one, so no executor callback would make it look again)
        entities = len(list(self.subscriptions)) + len(list(self.clients))
        if self.spinner is None or entities != self.subscription_count:
            self.spinner = Spinner(self, self.executor_)
            self.subscription_count = entities
        self.spinner.spin_once(int(timeout * 1e9))

    def _call(self, client, request, timeout: float):
        if not client.wait_for_service(timeout_sec=timeout):
            raise TimeoutError(f'service {client.srv_name} not available')
        future = client.call_async(request)
        self.spin_until(future.done, timeout)
        if not future.done():
            raise TimeoutError(f'service {client.srv_name} did not answer')
        return future.result()

    def set_agent_parameters(self, timeout: float = 10.0, **values) -> None:
        request = SetParameters.Request(
            parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
        for result in self._call(self.agent_params, request, timeout).results:
            if not result.successful:
                raise RuntimeError(f'agent refused {values}: {result.reason}')

    def reset_env(self, timeout: float = 10.0) -> str:
        response = self._call(self.env_reset, Trigger.Request(), timeout)
        if not response.success:
            raise RuntimeError(f'env reset failed: {response.message}')
        return response.message


# --- topic handlers -------------------------------------------------------------------------

class RegretRows:
    """The env's ``regret`` rows of episode ``episode``: per env row the pulls seen, the
    optimal ones and the cumulative regret at the latest step; env 0's step by step."""
    topic, msg_type, qos = contract.TOPIC_REGRET, Float64MultiArray, contract.STATS_QOS

    def __init__(self, runs: int = 1, episode: int = 0):
        self.episode = episode
        self.steps: dict[int, tuple[float, float, bool]] = {}   # env 0: step -> (Δ, sum, optimal)
        self.pulls = np.zeros(runs, dtype=np.int64)             # latest step per env row
        self.optimal = np.zeros(runs, dtype=np.int64)
        self.cumulative = np.zeros(runs)

    def on_message(self, data: bytes) -> None:
        b = codec.decode_regret(data)
        mine = (b.episode_id == self.episode) & (b.env_index < self.pulls.shape[0])
        rows, steps = b.env_index[mine], b.step_id[mine]
        np.add.at(self.optimal, rows, b.optimal[mine].astype(np.int64))
        latest = steps >= self.pulls[rows]
        self.pulls[rows[latest]] = steps[latest]
        self.cumulative[rows[latest]] = b.cumulative_regret[mine][latest]
        first = rows == 0
        for k, d, total, o in zip(steps[first].tolist(), b.expected_regret[mine][first].tolist(),
                                  b.cumulative_regret[mine][first].tolist(),
                                  b.optimal[mine][first].tolist()):
            self.steps[k] = (d, total, bool(o))


class ActionRows:
    """The agent's ``action`` rows of env 0 in episode ``episode``: step -> action. Doubles the
    messages an observer handles per pull; one that falls behind loses some (the topic keeps a
    bounded history), and the regret rows name the arm pulled whenever the arms differ."""
    topic, msg_type, qos = contract.TOPIC_ACTION, Int64MultiArray, contract.STREAM_QOS

    def __init__(self, episode: int = 0):
        self.episode = episode
        self.actions: dict[int, int] = {}

    def on_message(self, data: bytes) -> None:
        b = codec.decode_action(data)
        mine = (b.env_index == 0) & (b.episode_id == self.episode)
        self.actions.update(zip(b.step_id[mine].tolist(), b.action[mine].tolist()))


class ActionCounts:
    """The agent's latched ``action_counts`` snapshot: pulls per arm, one row per env row."""
    topic, msg_type, qos = contract.TOPIC_ACTION_COUNTS, Int64MultiArray, contract.LATCHED_QOS

    def __init__(self):
        self.counts: np.ndarray | None = None

    def on_message(self, data: bytes) -> None:
        self.counts = codec.decode_action_counts(data)
