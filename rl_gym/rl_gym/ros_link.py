"""The ROS side of the Gymnasium client: one node in a context of its own, spun in the
caller's thread.

No thread is started: every call that waits (attach, reset, step) spins the client's own node
until what it waits for has come, or raises :class:`RosEnvError` with what it waited for.
The node lives in its own ``rclpy.Context`` (its own DDS participant), so it neither needs nor
disturbs the caller's ``rclpy.init``, and :meth:`RosLink.close` takes everything down with it.

The run followed is chosen by the agent node's own rules (``rl_agent_node.run_binding``): the
description of the env node named ``<namespace>/<env_node>`` in the graph; its participant's
state and reward messages only (others are dropped unread); left only when that participant has
left the graph.
"""
from __future__ import annotations

import secrets
import time

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64MultiArray, Int64MultiArray, String
from std_srvs.srv import Trigger

from rl_agent_node.run_binding import Graph, RunBinding
from rl_msgs_py import codec, contract
from rl_runtime import hot_path
from rl_runtime.hot_path import create_hot_subscription, take_only_from
from rl_runtime.node_main import flush_publishers
from rl_runtime.writer_ids import participant

# The graph is looked at this often while waiting (a node that left, a restarted env).
GRAPH_PERIOD = 0.25
# The longest single wait inside a waiting loop.
SPIN_SLICE_NS = 50_000_000
# A state message has at most two rows per env (final row and next episode's first), a reward
# message one (rl_msgs_py/README.md, "Sizes").
STATE_ROWS_PER_ENV, REWARD_ROWS_PER_ENV = 2, 1
# The shortest interval between two episode statistics messages (what an agent node keeps).
STATS_PERIOD = 0.05
# At close, the longest wait for reliable readers to acknowledge what was published last (none
# when every reader has: the usual case).
CLOSE_FLUSH_SECONDS = 3.0
# What the graph says of a writer whose node is not announced yet (rmw's name; the agent
# node's look at the graph reads it too, but importing that module costs seconds).
UNKNOWN_NODE = '_NODE_NAME_UNKNOWN_'


class RosEnvError(RuntimeError):
    """The env node is not there, went away, restarted or did not answer in time."""


class EnvNodeNotFound(RosEnvError):
    pass


class EnvNodeLost(RosEnvError):
    pass


class EnvNodeRestarted(RosEnvError):
    pass


class EnvTimeout(RosEnvError, TimeoutError):
    pass


class RosLink:
    """Attaches to the env node ``<namespace>/<env_node>``; the caller's handlers get each
    run followed (``on_run(description)``) and its decoded batches (``on_state(batch)``,
    ``on_reward(batch)``)."""

    def __init__(self, namespace: str, env_node: str = 'env_node', node_name: str = '',
                 timeout: float = 10.0):
        self.namespace = '/' + namespace.strip('/') if namespace.strip('/') else '/'
        self.env_node = contract.qualified(self.namespace, env_node)
        self.timeout = float(timeout)
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.closed = False
        try:
            self.node = rclpy.create_node(
                node_name or f'gym_client_{secrets.token_hex(3)}', namespace=self.namespace,
                context=self.context)
            self.executor = SingleThreadedExecutor(context=self.context)
            self.executor.add_node(self.node)
            self.binding = RunBinding(self.env_node)
            self.graph = Graph()
            self.graph_looked_at = float('-inf')
            self.description: dict | None = None
            self.participant: bytes | None = None
            self.restarted = False     # a new run was followed since the caller last asked
            self.num_envs = 1          # the followed run's (sizes the stream readers' limits)
            # The caller's handlers: on_run(description) for each run followed (a restarted
            # env's too, before its first states), then that run's decoded batches.
            self.on_run = self.on_state = self.on_reward = None
            self.description_topic = self.node.resolve_topic_name(contract.TOPIC_DESCRIPTION)
            create_hot_subscription(self.node, String, contract.TOPIC_DESCRIPTION,
                                    self._on_description, contract.LATCHED_READER_QOS,
                                    with_writer=True)
            # Rewards first: drained in this order, a step's reward is usually in before its
            # state.
            self.reward_sub = create_hot_subscription(
                self.node, Float64MultiArray, contract.TOPIC_REWARD, self._on_reward,
                contract.STREAM_READER_QOS, with_writer=True)
            self.state_sub = create_hot_subscription(
                self.node, Float64MultiArray, contract.TOPIC_STATE, self._on_state,
                contract.STREAM_READER_QOS, with_writer=True)
            self.reset_client = self.node.create_client(Trigger, contract.SERVICE_RESET)
            # The client is the run's agent: its finished episodes go out as an agent's do,
            # so monitors, the recorder and rl_bag's analyze see a run like any other.
            self.stats_pub = self.node.create_publisher(
                Float64MultiArray, contract.TOPIC_EPISODE_STATS, contract.STATS_QOS)
            self.stats_pending: list = []
            self.stats_sent_at = float('-inf')
            # Created at the first reset: an env node that starts its episodes once an agent
            # is matched (start: auto) must not start them before that reset is asked for.
            self.action_pub = None
            self.action_continuous = False
            self.spinner = hot_path.Spinner(self.node, self.executor)
        except BaseException:
            self.close()
            raise

    # --- waiting ---------------------------------------------------------------------------

    def spin_until(self, predicate, timeout: float | None, what) -> None:
        """Spins until ``predicate()``; raises EnvTimeout (``what``, a text or a function
        giving one, says what was awaited), EnvNodeLost when the env followed leaves the
        graph, EnvNodeRestarted when another run of it is followed meanwhile."""
        deadline = time.monotonic() + (self.timeout if timeout is None else timeout)
        def said() -> str:   # worded only for an error
            return what() if callable(what) else what
        while not predicate():
            now = time.monotonic()
            if now >= deadline:
                raise EnvTimeout(f'{self.env_node}: no answer within '
                                 f'{self.timeout if timeout is None else timeout:g} s while '
                                 f'waiting for {said()}')
            self.spinner.spin_once(min(SPIN_SLICE_NS, int((deadline - now) * 1e9) + 1))
            if now - self.graph_looked_at >= GRAPH_PERIOD:
                self.follow()
                if self.description is not None and self.participant is not None \
                        and self.participant not in self.graph.named:
                    raise EnvNodeLost(f'{self.env_node} left the graph (stopped or crashed) '
                                      f'while the client waited for {said()}')
            if self.restarted:
                raise EnvNodeRestarted(
                    f'{self.env_node} restarted (a new run, {self.description["run_id"]:x}) '
                    f'while the client waited for {said()}: the episodes in flight are lost; '
                    f'reset() starts new ones on the new run')

    def look_at_graph(self) -> None:
        named, others = set(), set()
        for info in self.node.get_publishers_info_by_topic(self.description_topic):
            if info.node_name != UNKNOWN_NODE:
                node = contract.qualified(info.node_namespace, info.node_name)
                (named if node == self.env_node else others).add(
                    participant(bytes(info.endpoint_gid)))
        self.graph = Graph(frozenset(named), frozenset(others))
        self.graph_looked_at = time.monotonic()

    def follow(self) -> None:
        """Looks at the graph; follows the run the binding rules say to."""
        self.look_at_graph()
        follow, _ = self.binding.next(self.graph)
        if follow is None:
            return
        self.binding.followed(follow)
        restarted = self.description is not None
        self.description, self.participant = follow.description, follow.participant
        self.num_envs = int(follow.description['num_envs'])
        for sub in (self.state_sub, self.reward_sub):
            take_only_from(sub, follow.participant)
        self.restarted = self.restarted or restarted
        if self.on_run is not None:
            self.on_run(follow.description)

    def attach(self, timeout: float | None = None) -> dict:
        """The description of the env node's run (waits for one)."""
        timeout = self.timeout if timeout is None else timeout
        try:
            self.spin_until(lambda: self.description is not None, timeout,
                            'its description')
        except EnvTimeout:
            raise EnvNodeNotFound(
                f'no env node {self.env_node} within {timeout:g} s (no description on '
                f'{self.description_topic}); start one, e.g. `scripts/ros2 run rl_env_node '
                f'env_node --ros-args -r __ns:={self.namespace}`, in the same ROS_DOMAIN_ID '
                f'and discovery range') from None
        return self.description

    # --- callbacks (hot path) ----------------------------------------------------------------

    def _on_description(self, data: bytes, writer: bytes | None) -> None:
        try:
            description = codec.decode_description(deserialize_message(data, String),
                                                   run=True)
        except Exception:  # noqa: BLE001 - whatever the bytes are, not a run to follow
            return
        who = participant(writer)
        if who is not None and not self.graph.knows(who):
            self.look_at_graph()
        self.binding.on_description(description, who, self.graph)
        self.follow()

    def _decode(self, decoder, data: bytes, rows_per_env: int):
        if not data or self.description is None:
            return None      # another participant's (dropped unread), or before a run
        try:
            return decoder(data, max_rows=rows_per_env * self.num_envs)
        except codec.ContractError:
            return None

    def _on_state(self, data: bytes, writer: bytes | None = None) -> None:
        observation_size = int(self.description.get('observation_size', 1)) \
            if self.description else 1
        batch = self._decode(lambda d, max_rows: codec.decode_state(d, observation_size,
                                                                    max_rows),
                             data, STATE_ROWS_PER_ENV)
        if batch is not None and self.on_state is not None:
            self.on_state(batch)

    def _on_reward(self, data: bytes, writer: bytes | None = None) -> None:
        batch = self._decode(codec.decode_reward, data, REWARD_ROWS_PER_ENV)
        if batch is not None and self.on_reward is not None:
            self.on_reward(batch)

    # --- outputs -----------------------------------------------------------------------------

    def call_reset(self, what: str) -> str:
        """Calls the env's reset service; returns its answer (refusals raise)."""
        self.spin_until(self.reset_client.service_is_ready, None,
                        f'its reset service ({what})')
        future = self.reset_client.call_async(Trigger.Request())
        self.spin_until(future.done, None, f'the answer of its reset service ({what})')
        response = future.result()
        if not response.success:
            raise RosEnvError(f'{self.env_node} refused the reset ({what}): {response.message}')
        return response.message

    @property
    def continuous(self) -> bool:
        """Whether the run takes its actions on ``continuous_action`` (Float64 rows, contract
        v3) rather than ``action``: what its description says."""
        return (self.description or {}).get('action_topic') == contract.TOPIC_CONTINUOUS_ACTION

    def ensure_action_publisher(self) -> None:
        """The action publisher of the run's action topic, matched with every reader of it the
        graph shows (the env's, a recorder's): an answer published before would be lost to
        them (the env's loss costs a republish period, a recorder's a hole in the bag)."""
        continuous = self.continuous
        if self.action_pub is not None and self.action_continuous != continuous:
            self.node.destroy_publisher(self.action_pub)   # a restarted env of another kind
            self.action_pub = None
        if self.action_pub is None:
            self.action_continuous = continuous
            self.action_pub = self.node.create_publisher(
                Float64MultiArray if continuous else Int64MultiArray,
                contract.TOPIC_CONTINUOUS_ACTION if continuous else contract.TOPIC_ACTION,
                contract.STREAM_QOS)
            self.encode_actions = codec.encode_continuous_action_raw if continuous \
                else codec.encode_action_raw
        topic = self.action_pub.topic_name
        self.spin_until(lambda: self.action_pub.get_subscription_count() >= max(
            1, self.node.count_subscribers(topic)), None, 'its action readers to match')

    def publish_actions(self, batch) -> None:
        self.action_pub.publish(self.encode_actions(batch))

    def publish_episode_stats(self, rows, flush: bool = False) -> None:
        """Statistics rows of finished episodes, coalesced as an agent's are: at most one
        message per STATS_PERIOD while episodes keep ending (the rest at the next step, or
        at ``flush``)."""
        if rows is not None and len(rows):
            self.stats_pending.append(rows)
        now = time.monotonic()
        if self.stats_pending and (flush or now - self.stats_sent_at >= STATS_PERIOD):
            batch = np.concatenate(self.stats_pending)
            self.stats_pending.clear()
            self.stats_sent_at = now
            self.stats_pub.publish(codec.encode_episode_stats_raw(batch))

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        try:
            node = getattr(self, 'node', None)
            if node is not None:
                if getattr(self, 'stats_pending', None):
                    self.publish_episode_stats(None, flush=True)
                # Whatever went out last (the last statistics, the last actions) reaches its
                # reliable readers (a recorder lagging under load) before the node goes.
                flush_publishers(node, CLOSE_FLUSH_SECONDS)
                executor = getattr(self, 'executor', None)
                if executor is not None:
                    executor.shutdown()
                node.destroy_node()
        finally:
            self.context.try_shutdown()
