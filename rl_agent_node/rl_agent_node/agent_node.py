"""ROS 2 node running an RL algorithm against one or more env nodes, learning only from ROS.

A thin adapter: the algorithms are pure (``rl_agent_node.algorithms``) and the lock-step logic
is :class:`rl_agent_node.agent_server.StreamServer` (one per env followed) over a shared
:class:`AgentCore`. This node decodes states and rewards (hot path: serialized bytes), hands
them over, publishes the answers, the episode statistics, Q-table snapshots and diagnostics,
follows each env's run (the rules are :class:`rl_agent_node.run_binding.RunBinding`'s: this
node tells it what the graph shows and what arrives), and checkpoints.
"""
from __future__ import annotations

import secrets
import time
from dataclasses import dataclass

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64MultiArray, Int64MultiArray, String
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from rl_agent_node import checkpoints
from rl_agent_node.a3c_link import GradientLink
from rl_agent_node.agent_server import AgentCore, StepCounter, StreamServer
from rl_agent_node.algorithms import ALGORITHMS, DescriptionError, build_algorithm, env_spec
from rl_agent_node.convergence import ConvergenceConfig, make_rule
from rl_agent_node.run_binding import Follow, Graph, Refusal, RunBinding
from rl_core.checkpoint import CheckpointError, SaveFailures
from rl_core.checkpoint_config import CheckpointConfig
from rl_core.config import ConfigError, param
from rl_core.goals import success_rule
from rl_msgs_py import codec, contract, model_codec, view_codec
from rl_runtime import hot_path
from rl_runtime.hot_path import (create_hot_subscription, graph_participants,
                                 ignored_participants, lost_messages, spare_participants,
                                 take_only_from, takes_writers)
from rl_runtime.node_main import chosen, run_node
from rl_runtime import writer_ids
from rl_runtime.control import ControlCalls
from rl_runtime.managed import AUTOSTART_DOC, ManagedNode, built_parameters
from rl_runtime.node_binding import graph_of
from rl_runtime.writer_ids import GUID_PREFIX_BYTES, REQUIRE_DOC, participant
from rl_runtime.ros_params import apply_runtime_changes, declare_configs

MODES = ('train', 'eval')
# Finished episodes' statistics go out coalesced, at most once per this many seconds (the rest
# from the housekeeping timer): a fast run ends episodes in every batch, and each message
# costs the agent a delivery to every reader.
STATS_PERIOD = 0.05
# A description writer in the graph this long without a description taken from it: it was
# lost (pushed out of the reader), and the agent subscribes again, at most once a period.
DESCRIPTION_GRACE = 2.0
RESUBSCRIBE_PERIOD = 5.0
# A description from a participant the graph snapshot does not know makes the agent look at
# the graph again, at most once a period (the housekeeping timer looks every 0.2 s anyway).
GRAPH_LOOK_PERIOD = 0.05
# Models kept from participants not (yet) followed: a bound on what a crowd of rogues costs.
MAX_MODELS = 64
# Rows per env a message of the followed env holds at most: an ended episode's final state and
# the next one's first share a state message; a reward message has one row per env.
STATE_ROWS_PER_ENV, REWARD_ROWS_PER_ENV = 2, 1


@dataclass(frozen=True)
class AgentNodeConfig(CheckpointConfig):
    # The checkpoint block (load_path, save_path, resume, checkpoint_period) is the one every
    # saving node shares; the agent also saves when training ends.
    algorithm: str = param('q_learning', 'Learning algorithm.', choices=tuple(ALGORITHMS))
    seed: int = param(0, 'Seed of the agent\'s random generators (exploration, tie-breaking; '
                         'a per-row algorithm\'s row r uses seed + r).', low=0, high=2**31 - 1)
    mode: str = param('train', 'train: explore and learn; eval: greedy, no learning. '
                               'May be switched while running.', choices=MODES, runtime=True)
    env_namespaces: tuple[str, ...] = param(
        (), 'The env nodes to follow, by namespace (relative names resolve in this node\'s '
            'namespace); empty: the env of this node\'s own namespace. Their env rows are '
            'numbered one after the other, in the order their descriptions arrive.')
    train_episodes: int = param(0, 'Switch to eval by itself after this many training '
                                   'episodes (0: train until told otherwise).',
                                low=0, high=10**9)
    stats_window: int = param(100, 'Episodes in the running success rate (and in the mean '
                                   'return of train_until_solved).', low=1, high=10**6)
    train_until_solved: bool = param(
        False, 'Switch to eval by itself once the mean return of the last stats_window '
               'training episodes is at least solved_return (Gymnasium\'s "solved").')
    solved_return: float = param(0.0, 'The mean return that solves the env, for '
                                      'train_until_solved (an env spec\'s reward_threshold: '
                                      'CartPole-v1 475).', low=-1e12, high=1e12)
    q_table_every: int = param(100, 'Training episodes between Q-table snapshots (0: only '
                                    'when the mode changes).', low=0, high=10**9)
    snapshot_period: float = param(
        0.0, 'Seconds between Q-table (and action count) snapshots while learning, for long '
             'episodes such as a bandit\'s T pulls (0: only per q_table_every episodes).',
        low=0.0, high=3600.0)
    require_writer_ids: bool = param(False, REQUIRE_DOC)
    env_node: str = param(
        'env_node', 'Name of the env node to follow in each env namespace: only the '
                    'description writer the graph shows as that node is followed.')
    # What a description (or model) may declare at most (docs/security.md): checked before
    # anything is built from it.
    max_num_envs: int = param(contract.MAX_NUM_ENVS, 'Most envs a followed env may serve.',
                              low=1, high=2**31 - 1)
    max_states: int = param(contract.MAX_STATES, 'Most states of a followed env.',
                            low=1, high=2**31 - 1)
    max_actions: int = param(contract.MAX_ACTIONS, 'Most actions of a followed env.',
                             low=1, high=2**31 - 1)
    max_table_entries: int = param(
        contract.MAX_TABLE_ENTRIES, 'Most entries of a table built for a followed env (a '
        'Q-table, per-env arm estimates, a model\'s states x actions x states).',
        low=1, high=2**40)
    checkpoint_every: int = param(0, 'Training episodes between checkpoints (0: none).',
                                  low=0, high=10**9)
    lock_control: bool = param(
        False, 'Refuse every runtime parameter change (set_parameters: mode, the algorithm\'s '
               'runtime parameters) and every release_env call (this node\'s own switch to '
               'eval still happens). Either way each one is logged at WARN and counted.')
    autostart: bool = param(True, AUTOSTART_DOC)

    @property
    def limits(self) -> codec.DescriptionLimits:
        return codec.DescriptionLimits(self.max_num_envs, self.max_states, self.max_actions,
                                       self.max_table_entries)


class EnvStream:
    """One env node the agent follows: its topics, the run it is bound to, its server."""

    def __init__(self, node: 'AgentNode', namespace: str | None):
        self.node = node
        self.namespace = namespace            # None: the agent's own namespace
        self.server: StreamServer | None = None
        self.description: dict | None = None
        # The DDS participant (writer_ids.participant) of the followed run's description:
        # state and reward messages of any other writer are foreign, whatever they claim.
        self.participant: bytes | None = None
        self.model = None                      # the followed run's env's model

        def topic(name):
            return name if namespace is None else contract.qualified(namespace, name)
        self.binding = RunBinding(contract.qualified(namespace or node.get_namespace(),
                                        node.config.env_node))
        self.graph = Graph()                   # the description writers, as last looked at
        self.graph_looked_at = float('-inf')
        self.state_topic = topic(contract.TOPIC_STATE)
        self.description_topic = node.resolve_topic_name(topic(contract.TOPIC_DESCRIPTION))
        self.topic = topic
        self.action_pub = node.create_publisher(Int64MultiArray, topic(contract.TOPIC_ACTION),
                                                contract.STREAM_QOS)
        self.continuous_pub = None      # continuous_action, made for a run with Box actions
        # What the run followed takes: its answers' publisher and encoder, its state columns.
        self.answer_pub, self.encode_action = self.action_pub, codec.encode_action_raw
        self.observation_columns = 1
        # The description is taken with its writer's GID: the run is bound to that participant.
        self.description_sub = self.subscribe_descriptions()
        self.heard: set[bytes] = set()              # description writers taken from
        self.unheard_since: dict[bytes, float] = {}  # writers in the graph, not yet taken from
        self.retried: set[bytes] = set()             # writers subscribed again for
        self.resubscribed_at = float('-inf')
        # Models by the participant that latched them: the run bound is planned with its own
        # env's model, never with one a rogue or a replayed bag latched first.
        # participant -> (the run id its model names, None for a v2 model; the model)
        self.models: dict[bytes | None, tuple] = {}
        if node.needs_model:
            create_hot_subscription(node, Float64MultiArray, topic(contract.TOPIC_MODEL),
                                    self.on_model_data, contract.LATCHED_READER_QOS,
                                    with_writer=True)
        # Rewards first: when both are waiting, the hot path drains them in this order, so a
        # state finds its reward in and is answered at once instead of being held.
        # Deactivated, the agent holds them: no answer until activate.
        self.reward_sub = create_hot_subscription(
            node, Float64MultiArray, topic(contract.TOPIC_REWARD),
            node.held_while_inactive(self.on_reward), contract.STREAM_READER_QOS,
            with_writer=True)
        self.state_sub = create_hot_subscription(
            node, Float64MultiArray, self.state_topic, node.held_while_inactive(self.on_state),
            contract.STREAM_READER_QOS, with_writer=True)

    def use_spaces(self, spec) -> None:
        """The state rows and actions of the run followed, as the algorithm's ``spec`` reads
        its spaces: a vector observation has its own columns; Box actions travel on
        ``continuous_action`` (contract v3), from a publisher made the first time."""
        self.observation_columns = spec.observation_size or 1
        if spec.action_size is None:
            self.answer_pub, self.encode_action = self.action_pub, codec.encode_action_raw
            return
        if self.continuous_pub is None:
            self.continuous_pub = self.node.create_publisher(
                Float64MultiArray, self.topic(contract.TOPIC_CONTINUOUS_ACTION),
                contract.STREAM_QOS)
        self.answer_pub = self.continuous_pub
        self.encode_action = codec.encode_continuous_action_raw

    # --- slow path: descriptions and models --------------------------------------------------

    def subscribe_descriptions(self):
        return create_hot_subscription(self.node, String, self.description_topic,
                                       self.on_description_data, contract.LATCHED_READER_QOS,
                                       with_writer=True)

    def recover_lost_descriptions(self) -> None:
        """A latched description pushed out of the reader before it was taken (by a burst of
        other writers' descriptions) is never sent again to that reader; a new reader gets
        every writer's latest at once. So when a description writer has been in the graph for
        DESCRIPTION_GRACE without one taken from it, the agent subscribes again."""
        now = time.monotonic()
        if now - self.resubscribed_at < RESUBSCRIBE_PERIOD or \
                not takes_writers(self.description_sub):
            return
        writers = {bytes(info.endpoint_gid)
                   for info in self.node.get_publishers_info_by_topic(self.description_topic)}
        self.unheard_since = {w: self.unheard_since.get(w, now) for w in writers - self.heard}
        # Once per writer: one that never publishes, or offers an incompatible QoS, costs one.
        overdue = [w for w, since in self.unheard_since.items()
                   if now - since >= DESCRIPTION_GRACE and w not in self.retried]
        if not overdue:
            return
        self.node.get_logger().info(f'{self.state_topic}: the description of '
                                    f'{len(overdue)} writer(s) never arrived; subscribing again')
        self.node.destroy_subscription(self.description_sub)
        self.description_sub = self.subscribe_descriptions()
        self.retried.update(self.unheard_since)
        self.resubscribed_at = now
        self.node.counters['description_resubscriptions'] += 1

    def look_at_graph(self) -> None:
        """The description writers' participants the graph shows for the env node followed,
        and for other nodes (a writer whose node is not announced yet is in neither)."""
        self.graph = graph_of(self.node.get_publishers_info_by_topic(self.description_topic),
                              self.binding.node)
        self.graph_looked_at = time.monotonic()

    def report(self, refusal: Refusal | None) -> None:
        """A refusal's WARN line, the first time for its writer (each one is counted)."""
        if refusal is not None and refusal.first:
            writer = refusal.participant.hex() if refusal.participant else 'unknown'
            self.node.get_logger().warn(f'{self.state_topic}: {refusal.text} (writer '
                                        f'{writer}; its further refusals are only counted)')

    def on_description_data(self, data: bytes, writer: bytes | None) -> None:
        if writer is not None:
            self.heard.add(writer)
        publisher = participant(writer)
        if self.binding.refused_unread(publisher, self.graph):
            return
        try:   # whatever the bytes are: every error is the contract's refusal of them
            description = codec.decode_description(deserialize_message(data, String),
                                                   self.node.config.limits, run=True)
        except codec.ContractError as exc:
            self.report(self.binding.refuse_undecodable(publisher, exc.reason, exc.detail))
            return
        except Exception as exc:  # noqa: BLE001 - not a String at all
            self.report(self.binding.refuse_undecodable(publisher, contract.MALFORMED,
                                                        str(exc)))
            return
        self.on_description(description, publisher)

    def on_description(self, description: dict, publisher: bytes | None) -> None:
        if publisher is not None and not self.graph.knows(publisher) and \
                time.monotonic() - self.graph_looked_at >= GRAPH_LOOK_PERIOD:
            self.look_at_graph()
        self.report(self.binding.on_description(description, publisher, self.graph))
        self.node.try_bind(self)

    def on_model_data(self, data: bytes, writer: bytes | None) -> None:
        publisher = participant(writer)
        if publisher in self.models:
            return
        try:   # bounded before anything is allocated for it
            run_id, model = model_codec.decode_model_run(
                deserialize_message(data, Float64MultiArray), self.node.config.limits)
        except codec.ContractError as exc:
            self.report(self.binding.refuse_undecodable(publisher, exc.reason,
                                                        f'model: {exc.detail}'))
            return
        except Exception as exc:  # noqa: BLE001 - whatever the bytes are, they are not a model
            self.report(self.binding.refuse_undecodable(publisher, contract.MALFORMED,
                                                        f'model: {exc}'))
            return
        if len(self.models) >= MAX_MODELS:   # the oldest not bound goes
            oldest = next((p for p in self.models if p != self.participant), None)
            self.models.pop(oldest, None)
        self.models[publisher] = (run_id, model)
        self.node.get_logger().info(f'model received: {model.n_states} states x '
                                    f'{model.n_actions} actions')
        self.node.try_bind(self)

    # --- hot path ---------------------------------------------------------------------------

    def _decode(self, decoder, data: bytes, writer: bytes | None, rows_per_env: int):
        server = self.server
        if server is None:
            self.node.counters['ignored_before_description'] += 1
            return None
        if self.participant is not None and (writer is None or writer[:GUID_PREFIX_BYTES]
                                             != self.participant):
            server.counters['rejected_foreign'] += 1   # not the followed env's writer
            return None
        try:
            batch = decoder(data, max_rows=rows_per_env * server.num_rows)
        except codec.ContractError as exc:
            server.counters[f'rejected_{exc.reason}'] += 1
            return None
        return batch

    def on_state(self, data: bytes, writer: bytes | None = None) -> None:
        batch = self._decode(self.decode_state, data, writer, STATE_ROWS_PER_ENV)
        if batch is not None:
            self.node.dispatch(self, self.server.on_state(batch))

    def decode_state(self, data: bytes, max_rows: int):
        return codec.decode_state(data, self.observation_columns, max_rows)

    def on_reward(self, data: bytes, writer: bytes | None = None) -> None:
        batch = self._decode(codec.decode_reward, data, writer, REWARD_ROWS_PER_ENV)
        if batch is not None:
            self.node.dispatch(self, self.server.on_reward(batch))


class AgentNode(ManagedNode):
    """A managed node (rl_runtime.managed): configure builds the algorithm and the streams
    from the parameters; deactivated, it holds the envs' states and rewards until activate."""

    def __init__(self):
        super().__init__('agent_node')
        self.read_parameters()
        self.add_on_set_parameters_callback(self.on_set_parameters)
        self.start_lifecycle(self.config.autostart)

    def read_parameters(self) -> None:
        # --- parameters (one block; validated here, and again at each configure) ---
        self.config, self.algo_config, self.stop_config = declare_configs(
            self, parameter_configs, managed=True)
        self.entry = ALGORITHMS[self.config.algorithm]
        self.rebuild_parameters = built_parameters(AgentNodeConfig, self.entry.config_cls,
                                                   ConvergenceConfig)

    def build(self) -> None:
        self.read_parameters()
        self.start_state = check_configs(self.config, self.stop_config)
        # Planners plan from the env's exact model; the stopping rule evaluates with it.
        self.needs_model = self.entry.needs_model or self.stop_config.stop_rule != 'none'

        self.agent_id = secrets.randbits(contract.RUN_ID_BITS)
        self.core: AgentCore | None = None
        self.rows = 0                      # env rows numbered so far (all streams)
        self.counters = {'rejected_malformed': 0, 'ignored_before_description': 0,
                         'rejected_out_of_range': 0, 'rejected_foreign': 0,
                         'description_resubscriptions': 0}
        # Steering from outside: parameter changes and release_env, counted and logged; the
        # node's own mode switch (own_change) is neither.
        warn, locked = self.get_logger().warn, self.config.lock_control
        self.parameter_changes = ControlCalls('parameter_changes', 'parameter change', locked,
                                              warn)
        self.env_releases = ControlCalls('env_releases', 'release_env called', locked, warn)
        self.own_change = False
        self.last_checkpoint_episodes = 0
        self.checkpoint_due = False
        self.checkpoint_failures = SaveFailures(self.get_logger())
        self.snapshot_transitions = -1

        self.stats_pub = self.create_publisher(
            Float64MultiArray, contract.TOPIC_EPISODE_STATS, contract.STATS_QOS)
        self.stats_rows: list[np.ndarray] = []   # finished episodes not yet published
        self.stats_sent_at = 0.0
        self.q_pub = self.create_publisher(
            Float64MultiArray, contract.TOPIC_Q_TABLE, contract.SNAPSHOT_QOS)
        self.counts_pub = None   # created with an algorithm that counts its actions
        self.view_pub = None     # the live view's markers, created with the first table
        self.diagnostics_pub = self.create_publisher(
            DiagnosticArray, contract.TOPIC_DIAGNOSTICS, contract.MONITOR_QOS)
        self.writers_bound = writer_ids.require(self.get_logger(),
                                                self.config.require_writer_ids)
        namespaces = self.config.env_namespaces or ('',)
        self.streams = [EnvStream(self, self.resolve_namespace(ns)) for ns in namespaces]
        # Any env (a description writer) may be followed next: never ignored, however it
        # floods (it is refused message by message instead).
        spare_participants(self, lambda prefix: any(
            prefix in graph_participants(self.get_publishers_info_by_topic(s.description_topic))
            for s in self.streams))
        # An A3C worker: its gradients to the learner, the learner's parameters to it.
        self.gradient_link = GradientLink(self, self.algo_config.learner_namespace) \
            if self.entry.sends_gradients else None
        self.create_service(Trigger, contract.SERVICE_RELEASE_ENV, self.on_release_env)
        self.create_timer(1.0, self.publish_diagnostics)
        self.create_timer(0.2, self.on_housekeeping)
        if self.config.snapshot_period > 0.0:
            self.create_timer(self.config.snapshot_period, self.on_snapshot_timer)
        if self.config.checkpoint_period > 0.0:
            self.create_timer(self.config.checkpoint_period, self.request_checkpoint)
        self.get_logger().info(
            f'{self.config.algorithm} agent (seed {self.config.seed}, mode {self.config.mode}); '
            f'waiting for the env description on '
            f'{", ".join(s.state_topic.rsplit("/", 1)[0] or "." for s in self.streams)}')

    def resolve_namespace(self, namespace: str) -> str | None:
        if not namespace:
            return None
        if namespace.startswith('/'):
            return namespace.rstrip('/') or '/'
        return contract.qualified(self.get_namespace(), namespace)

    def make_stop_rule(self, description: dict, model):
        """(rule, evaluate) for the core, or (None, None) without a stopping rule."""
        if self.stop_config.stop_rule == 'none':
            return None, None
        horizon = (description.get('parameters') or {}).get('max_episode_steps')
        if not isinstance(horizon, int) or horizon <= 0:
            raise DescriptionError('the stopping rule needs the env\'s step limit '
                                   '(parameters.max_episode_steps)')
        started = time.monotonic()
        rule, evaluate = make_rule(self.stop_config, model, horizon, self.config.train_episodes)
        if rule.optimum is None:
            self.get_logger().warn('the best stationary value is out of reach of the exact '
                                   'search: only a plateau or train_episodes stop training')
        else:
            source = 'stop_optimum' if self.stop_config.stop_optimum else \
                f'the best stationary policy within {horizon} steps, computed in ' \
                f'{time.monotonic() - started:.1f} s'
            self.get_logger().info(
                f'stopping rule: converged at >= {1 - self.stop_config.stop_tolerance:g} x '
                f'{rule.optimum:.4f} ({source})')
        return rule, evaluate

    # --- checkpoints: checked at start-up, written atomically ------------------------------

    def save_checkpoint(self, why: str) -> None:
        if not self.config.save_path or self.core is None:
            return
        core = self.core
        path = self.config.save_path
        state = checkpoints.AgentState(
            self.config.algorithm, core.train_episodes_done, core.episodes_done, core.mode,
            convergence={} if core.rule is None else core.rule.state_dict())
        # Due again only after checkpoint_every more episodes, written or not.
        self.last_checkpoint_episodes = core.train_episodes_done
        if not self.checkpoint_failures.attempt(
                path, lambda: checkpoints.save(path, state, core.algorithm)):
            return
        self.get_logger().info(f'checkpoint ({why}): {self.config.save_path} after '
                               f'{core.train_episodes_done} training episodes')

    def request_checkpoint(self) -> None:
        self.checkpoint_due = True

    # --- parameters at runtime ------------------------------------------------------------

    def on_set_parameters(self, parameters):
        if self.unconfigured():
            return SetParametersResult(successful=True)   # the next configure reads them
        if self.own_change:
            return self.apply_parameters(parameters)
        changes = ', '.join(f'{p.name} := {p.value!r}' for p in parameters)
        refusal = self.parameter_changes.refusal()
        result = SetParametersResult(successful=False, reason=refusal) if refusal else \
            self.apply_parameters(parameters)
        self.parameter_changes.called(result.successful, changes if result.successful else
                                      f'{changes} refused: {result.reason}')
        return result

    def set_own_mode(self, mode: str) -> None:
        """Through the parameter service's own path, so `mode` reads it (lock or not)."""
        self.own_change = True
        try:
            self.set_parameters([Parameter('mode', value=mode)])
        finally:
            self.own_change = False

    def apply_parameters(self, parameters) -> SetParametersResult:
        # One it is built from says when it changes (rclpy asks this callback first).
        result = self._guard_rebuild_parameters(parameters)
        if not result.successful:
            return result
        result, node_cfg = apply_runtime_changes(self.config, parameters)
        if not result.successful:
            return result
        result, algo_cfg = apply_runtime_changes(self.algo_config, parameters)
        if not result.successful:
            return result
        if node_cfg.mode != self.config.mode:
            self.get_logger().info(f'mode {self.config.mode} -> {node_cfg.mode}')
        self.config, self.algo_config = node_cfg, algo_cfg
        if self.core is not None:
            self.core.set_mode(node_cfg.mode)
            self.core.algorithm.config = algo_cfg
            if any(p.name == 'epsilon' for p in parameters):
                self.core.algorithm.epsilon = algo_cfg.epsilon  # the decay restarts from it
            self.publish_q_table()
        return result

    # --- following env runs --------------------------------------------------------------------

    def try_bind(self, stream: EnvStream) -> None:
        """Follows the run the binding says to (stream.binding: nothing followed yet, or the
        followed env's participant has left the graph), once the agent can serve it."""
        follow, refusals = stream.binding.next(stream.graph)
        for refusal in refusals:
            stream.report(refusal)
        if follow is None:
            return
        if self.gradient_link is not None and not self.gradient_link.ready:
            return   # nothing to act with before the learner's first parameters
        description = follow.description
        try:   # every algorithm's needs, model or not
            spec = env_spec(self.config.algorithm, description, self.algo_config)
        except DescriptionError as exc:
            stream.report(stream.binding.cannot_follow(follow, str(exc)))
            return
        run_id, model = stream.models.get(follow.participant, (None, None))
        if run_id is not None and run_id != follow.run_id:   # another run's (contract v3)
            model = None
        if self.needs_model and model is None:   # its own env's model, once it is in
            if description.get('model') is False:
                who = self.config.algorithm if self.entry.needs_model else 'the stopping rule'
                stream.report(stream.binding.cannot_follow(
                    follow, f'{who} needs the env\'s model, and {description.get("env_id")} '
                            f'publishes none'))
            return
        num_rows = description['num_envs']
        grows = stream.server is None or stream.server.num_rows != num_rows
        try:
            if grows and self.entry.per_row and self.rows:
                raise DescriptionError('each env row is a run of its own: a per-row algorithm '
                                       'follows one env node with a fixed number of envs')
            self.ensure_core(description, num_rows, model)
        except DescriptionError as exc:   # this run is not one this agent can serve
            stream.report(stream.binding.cannot_follow(follow, f'{exc}; still waiting for '
                                                               f'a compatible env'))
            return
        self.follow(stream, follow, spec, model, num_rows, grows)

    def follow(self, stream: EnvStream, follow: Follow, spec, model, num_rows: int,
               grows: bool) -> None:
        stream.binding.followed(follow)
        description, run_id = follow.description, follow.run_id
        if grows:   # new rows, numbered after those of the streams already followed
            stream.server = StreamServer(self.core, num_rows, self.rows, run_id, self.agent_id,
                                         spec.n_states, spec.observation_size, spec.action_size)
            self.rows += num_rows
        else:
            stream.server.bind(run_id, num_rows)
        stream.description, stream.model = description, model
        stream.participant = follow.participant
        stream.use_spaces(spec)
        # Another participant's states and rewards are refused by their writer alone: not
        # even copied out of the middleware (a flood of them costs a GID compare each), and
        # one that floods messages longer than this env's longest is ignored by DDS.
        for subscription, topic, rows, size in (
                (stream.state_sub, contract.TOPIC_STATE, STATE_ROWS_PER_ENV,
                 stream.observation_columns),
                (stream.reward_sub, contract.TOPIC_REWARD, REWARD_ROWS_PER_ENV, 1)):
            take_only_from(subscription, stream.participant,
                           codec.stream_message_sizes(topic, rows * num_rows, size)[2])
        self.get_logger().info(
            f'{"env restarted" if follow.restarted else "env found"}: '
            f'{description.get("env_id")} x{num_rows} on {stream.state_topic} (run {run_id}, '
            f'rows {stream.server.row_offset}..{stream.server.row_offset + num_rows - 1})')

    def on_release_env(self, request, response):
        """The user's word: leave the runs followed (their env processes too, until they
        announce another run) and follow the next run of each env node, now or once one
        comes; until then the env followed is still answered."""
        refusal = self.env_releases.refusal()
        if refusal is None:
            for stream in self.streams:
                stream.binding.release()
                self.try_bind(stream)
        response.success = refusal is None
        response.message = f'refused: {refusal}' if refusal else '; '.join(
            f'{s.state_topic}: following run {s.binding.run_id}' if s.binding.bound else
            f'{s.state_topic}: the next run of {s.binding.node} will be followed'
            for s in self.streams)
        self.env_releases.called(response.success, response.message)
        return response

    def ensure_core(self, description: dict, num_rows: int, model) -> None:
        """The learner, built for the first run followed (raises DescriptionError, leaving
        nothing built, when this agent cannot serve it); a later run must have its spaces."""
        spaces = (description['observation_space'], description['action_space'])
        if self.core is not None:
            if spaces != self.spaces:
                raise DescriptionError(f'spaces {spaces}, learned for {self.spaces} (cleanup '
                                       f'and configure the agent to learn anew)')
            return
        algorithm = build_algorithm(self.config.algorithm, self.algo_config, description,
                                    self.config.seed, num_rows, model)
        rule, evaluate = self.make_stop_rule(description, model)
        core = AgentCore(algorithm, self.config.stats_window, self.config.train_episodes,
                         self.config.q_table_every, self.config.mode, rule=rule,
                         evaluate=evaluate, solved_return=self.config.solved_return
                         if self.config.train_until_solved else None,
                         success_rule=success_rule(description))
        if self.start_state is not None:
            path, state, algo_state = self.start_state
            try:
                algorithm.load_state_dict(algo_state)
                if rule is not None and state.convergence:
                    rule.load_state_dict(state.convergence)
            except (ValueError, KeyError) as exc:
                raise DescriptionError(f'the checkpoint {path} does not fit it: {exc}') \
                    from None
            core.train_episodes_done = state.train_episodes_done
            core.episodes_done = state.episodes_done
            self.last_checkpoint_episodes = state.train_episodes_done
        if self.gradient_link is not None:
            try:
                self.gradient_link.attach(algorithm)
            except DescriptionError as exc:   # the learner this worker was given: its own
                raise ConfigError('algorithm', f'{self.config.algorithm} cannot serve '
                                               f'{description.get("env_id")}: {exc}') from None
        self.core, self.spaces = core, spaces
        if self.start_state is not None:
            self.resume_mode()
            self.get_logger().info(f'started from {self.start_state[0]} '
                                   f'({core.train_episodes_done} training episodes done, '
                                   f'epsilon {algorithm.epsilon})')
        if algorithm.counts() is not None:
            self.counts_pub = self.create_publisher(
                Int64MultiArray, contract.TOPIC_ACTION_COUNTS, contract.SNAPSHOT_QOS)
        if self.entry.needs_model:
            self.get_logger().info(algorithm.summary())
            self.publish_q_table()

    def resume_mode(self) -> None:
        """A checkpoint taken after training ended starts in eval (with the kept policy when
        the stopping rule ended it), not training again."""
        core, budget = self.core, self.config.train_episodes
        stopped = core.rule is not None and core.rule.decision.stop
        if stopped:
            core.kept_policy = core.rule.best_table.argmax(axis=1)
        if stopped or (budget and core.train_episodes_done >= budget):
            core.set_mode('eval')
            if self.config.mode != 'eval':
                self.set_own_mode('eval')
            self.get_logger().info('training had ended in the checkpoint: evaluating')

    # --- the hot path's outputs ----------------------------------------------------------------

    def dispatch(self, stream: EnvStream, results) -> None:
        for actions, stats in results:
            if actions is not None:
                stream.answer_pub.publish(stream.encode_action(actions))
            if stats is not None:
                self.after_episodes(stats)
        if self.gradient_link is not None:
            self.gradient_link.send()

    def after_episodes(self, stats: np.ndarray) -> None:
        core = self.core
        self.stats_rows.append(stats)
        now = time.monotonic()
        if now - self.stats_sent_at >= STATS_PERIOD or core.switched_to_eval:
            self.publish_stats(now)
        if core.snapshot_due:
            self.publish_q_table()
        every = self.config.checkpoint_every
        if every and core.train_episodes_done - self.last_checkpoint_episodes >= every:
            self.checkpoint_due = True
        if core.switched_to_eval:
            rule = core.rule
            if rule is not None and rule.decision.stop:
                self.get_logger().info(
                    f'training stopped ({rule.decision.reason}) after '
                    f'{core.train_episodes_done} training episodes; acting with the best '
                    f'greedy policy seen (exact value {rule.best_value:.4f}, after '
                    f'{rule.best_episodes} episodes); switching to eval')
            elif core.solved_at == core.train_episodes_done:
                self.get_logger().info(
                    f'solved: the mean return of the last {core.stats_window} training '
                    f'episodes is {core.train_returns.mean():.2f} >= {core.solved_return:g} '
                    f'after {core.train_episodes_done} training episodes; switching to eval')
            else:
                self.get_logger().info(f'{core.train_episodes_done} training episodes done; '
                                       f'switching to eval')
            self.set_own_mode('eval')   # which publishes the Q-table of the switch
            self.save_checkpoint('training ended')

    def publish_stats(self, now: float | None = None) -> None:
        """The finished episodes' rows not yet published, in the order they ended."""
        if self.stats_rows:
            rows = self.stats_rows[0] if len(self.stats_rows) == 1 else \
                np.concatenate(self.stats_rows)
            self.stats_rows = []
            self.stats_pub.publish(codec.encode_episode_stats_raw(rows))
        self.stats_sent_at = time.monotonic() if now is None else now

    def publish_q_table(self) -> None:
        if self.core is None:
            return
        self.core.snapshot_due = False
        algorithm = self.core.algorithm
        row_axis = contract.ROW_AXIS_ENV if self.entry.per_row else contract.STATE_AXIS
        table = self.core.table()
        if table.shape[0] == 0:
            return   # a learner over observation vectors has no table to show
        self.q_pub.publish(codec.encode_q_table(table, row_axis))
        counts = algorithm.counts()
        if self.counts_pub is not None and counts is not None:
            self.counts_pub.publish(codec.encode_action_counts(counts, row_axis))
        self.publish_view(table, counts)

    def publish_view(self, table: np.ndarray, counts) -> None:
        """The live view of what was learned, with every Q-table: the greedy policy and V
        over a grid env's map, or the arms' estimates and pulls of a bandit run (row 0)."""
        description = next((s.description for s in self.streams if s.description), None)
        stamp = self.get_clock().now().to_msg()
        if description is None:
            return
        if description.get('map') and not self.entry.per_row and \
                view_codec.states_per_cell(description['map'], len(table)) == 1:
            # (a map of several states per cell, Taxi's, has no one greedy move per cell)
            if self.view_pub is None:
                self.view_pub = self.create_publisher(
                    MarkerArray, contract.TOPIC_POLICY_MARKERS, contract.LATCHED_QOS)
            self.view_pub.publish(view_codec.encode_policy_markers(
                description['map'], table, stamp,
                action_names=description.get('action_names') or view_codec.FROZEN_LAKE_ACTIONS))
        elif self.entry.per_row and counts is not None:
            if self.view_pub is None:
                self.view_pub = self.create_publisher(
                    MarkerArray, contract.TOPIC_BANDIT_MARKERS, contract.LATCHED_QOS)
            self.view_pub.publish(view_codec.encode_bandit_markers(table[0], counts[0], None,
                                                                   stamp))

    # --- slow path -------------------------------------------------------------------------------

    def on_housekeeping(self) -> None:
        self.publish_stats()
        for stream in self.streams:
            stream.recover_lost_descriptions()
            if stream.binding.candidates or stream.binding.bound:
                stream.look_at_graph()   # who is there: waiting writers' nodes, who left
                self.try_bind(stream)
        if self.checkpoint_due:
            self.checkpoint_due = False
            self.save_checkpoint('periodic')

    def on_snapshot_timer(self) -> None:
        transitions = sum(s.server.counters['transitions'] for s in self.streams if s.server)
        if transitions != self.snapshot_transitions:
            self.snapshot_transitions = transitions
            self.publish_q_table()

    def stream_counters(self) -> dict:
        total = dict(self.counters)
        for stream in self.streams:
            for key, value in stream.binding.counters.items():
                total[key] = total.get(key, 0) + value
            if stream.server is not None:
                for key, value in stream.server.counters.items():
                    total[key] = total.get(key, 0) + value
        return total

    def publish_diagnostics(self) -> None:
        self.publish_stats()    # every episode the counters count is out before them
        counters = self.stream_counters()
        for calls in (self.parameter_changes, self.env_releases):
            counters.update(calls.counters)
            calls.flush()
        counters['following'] = sum(s.server is not None for s in self.streams)
        counters['run_id'] = self.streams[0].binding.run_id or 0   # the first env's run
        counters['train_episodes'] = self.core.train_episodes_done if self.core else 0
        stepping = self.core.stepping if self.core else StepCounter()
        for mode, key in contract.STEPPING_KEYS.items():   # the counted env steps
            counters[f'{key}_steps'] = stepping.steps[mode]
            counters[f'{key}_step_seconds'] = f'{stepping.seconds[mode]:.6f}'
        if self.config.train_until_solved:
            counters['solved_episodes'] = self.core.solved_at if self.core else 0
        counters['checkpoint_failures'] = self.checkpoint_failures.count
        if self.gradient_link is not None:
            counters.update(self.gradient_link.counters)
        hot = hot_path.stats(self)
        counters.update(hot_messages=hot.messages, hot_busy_us=hot.busy_ns // 1000)
        counters['matched_action'] = sum(s.answer_pub.get_subscription_count()
                                         for s in self.streams)
        # Dropped by the middleware unseen (a burst overflowed the reader's history).
        lost = [lost_messages(sub, s.participant) for s in self.streams
                for sub in (s.state_sub, s.reward_sub)]
        counters['lost'] = sum(own for own, _ in lost)
        counters['lost_foreign'] = sum(other for _, other in lost)
        counters['ignored_participants'] = ignored_participants(self)
        rule = self.core.rule if self.core is not None else None
        if rule is not None:   # the stopping rule: values as text beside the counters
            counters.update(evaluations=rule.evaluations, stop_reason=rule.decision.reason,
                            stop_episodes=rule.last_episodes if rule.decision.stop else 0,
                            greedy_value=f'{rule.last_value or 0.0:.6f}',
                            best_value=f'{max(rule.best_value, 0.0):.6f}',
                            best_episodes=rule.best_episodes)
        warnings = []
        for stream in self.streams:
            publishers = self.count_publishers(stream.state_topic)
            counters['state_publishers'] = counters.get('state_publishers', 0) + publishers
            if publishers > 1:
                warnings.append(f'{publishers} publishers on {stream.state_topic}: following '
                                f'run {stream.server.run_id}' if stream.server else
                                f'{publishers} publishers on {stream.state_topic}')
        for warning in warnings:
            self.get_logger().warn(warning, throttle_duration_sec=10.0)
        # WARN with a warning; otherwise the codec's rule (anything rejected or lost).
        # (the missing writer binding was logged at start-up: here in every message only)
        warnings += [] if self.writers_bound else [writer_ids.UNBOUND]
        # (and a failing checkpoint was logged at ERROR when the failures began)
        warnings += ['checkpoints cannot be written'] if self.checkpoint_failures.streak else []
        level = DiagnosticStatus.WARN if warnings else None
        self.diagnostics_pub.publish(codec.encode_diagnostics(
            f'{self.get_fully_qualified_name()}: env input', counters,
            message='; '.join(warnings), stamp=self.get_clock().now().to_msg(), level=level))

    def close(self) -> None:
        if not self.configured():
            return
        # Last diagnostics, counting everything it did (a recording's final word).
        self.publish_diagnostics()   # (which publishes the statistics first)
        if self.config.save_path and self.core is not None:
            self.save_checkpoint('shutdown')


def check_configs(config: AgentNodeConfig, stop_config: ConvergenceConfig):
    """The start-up checks across the agent's configs; returns the checkpoint to start from,
    ``(path, state, algo_state)``, or None to start fresh. Raises :class:`ConfigError`."""
    entry = ALGORITHMS[config.algorithm]
    if stop_config.stop_rule != 'none':
        if entry.sends_gradients:
            raise ConfigError('stop_rule', f'{config.algorithm} acts with the learner\'s '
                                           f'parameters and does not own them: one worker '
                                           f'stopping would stop neither the learner nor the '
                                           f'others')
        if entry.needs_model or entry.per_row or entry.vector_actions is not None:
            raise ConfigError('stop_rule', f'{config.algorithm} does not train a Q-table on a '
                                           f'tabular env: it has nothing to stop (a learner '
                                           f'over observation vectors stops with '
                                           f'train_until_solved)')
        if config.train_episodes and config.train_episodes < stop_config.min_train_episodes:
            raise ConfigError('train_episodes', f'{config.train_episodes} is below '
                                                f'min_train_episodes '
                                                f'{stop_config.min_train_episodes}')
    start = config.start_path()
    if start is None:
        return None
    path, name = start
    try:
        state, algo_state = checkpoints.load(path)
    except CheckpointError as exc:
        raise ConfigError(name, str(exc)) from None
    if state.algorithm != config.algorithm:
        raise ConfigError(name, f'{path} is a {state.algorithm} checkpoint, this agent '
                                f'runs {config.algorithm}')
    return path, state, algo_state


def parameter_configs(values: dict) -> list:
    """The configs AgentNode declares for these parameter values: its own, its algorithm's and
    the stopping rule's."""
    return [AgentNodeConfig, ALGORITHMS[chosen(values, AgentNodeConfig, 'algorithm')].config_cls,
            ConvergenceConfig]


def main(args=None) -> int:
    return run_node(AgentNode, 'agent_node', args, parameter_configs)


if __name__ == '__main__':
    raise SystemExit(main())
