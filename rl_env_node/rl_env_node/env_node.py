"""ROS 2 node serving Gymnasium environments over the rl_msgs_py contract.

A thin adapter: the environments are Gymnasium vector envs (``rl_env_node.envs``) and the
lock-step logic is :class:`rl_env_node.env_server.EnvServer`; this node decodes actions, hands
them over, and publishes what comes back (a reward and a state message per step of the whole
batch). The action subscription is on the hot path (serialized bytes, drained by
``rl_runtime.hot_path``); timers and services go through the executor.
"""
from __future__ import annotations

import secrets
from dataclasses import dataclass

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import OccupancyGrid
from std_msgs.msg import Float64MultiArray, Int64MultiArray, String
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from rl_core.config import ConfigError, ValidatedConfig, param
from rl_env_node.env_server import (TWO_LANES_FROM, EnvServer, RepublishPolicy, StepOutput,
                                    default_lanes)
from rl_env_node.envs.registry import ENVIRONMENTS, entry_for
from rl_msgs_py import codec, contract, model_codec, view_codec
from rl_runtime import hot_path
from rl_runtime.hot_path import (create_hot_subscription, graph_participants,
                                 ignored_participants, lost_messages, spare_participants)
from rl_runtime.node_main import chosen, run_node
from rl_runtime.ros_params import declare_configs
from rl_runtime import writer_ids
from rl_runtime.control import ControlCalls
from rl_runtime.managed import AUTOSTART_DOC, ManagedNode, built_parameters
from rl_runtime.writer_ids import REQUIRE_DOC, participant

START_MODES = ('auto', 'on_reset')


@dataclass(frozen=True)
class EnvNodeConfig(ValidatedConfig):
    env_id: str = param(
        'FrozenLake-v1', f'Environment to serve: any id of Gymnasium\'s registry, or '
                         f'module:EnvName-v0 to import module first (where your env registers '
                         f'itself). {", ".join(ENVIRONMENTS)} are served by our vector envs; '
                         f'a module: id always takes the generic path (e.g. '
                         f'gymnasium.envs.toy_text:FrozenLake-v1).')
    seed: int = param(0, 'Seed of the first reset; environment i is seeded with seed + i.',
                      low=0, high=2**31 - 1)
    num_envs: int = param(1, 'Environments served side by side, one row each per message.',
                          low=1, high=65536)
    lanes: int = param(
        0, 'Lanes the envs are stepped in, each its own batch with its own state, reward and '
           'action messages: while the agent answers one lane the env steps another, so the '
           'two nodes compute at once (env i is in lane i * lanes // num_envs). 0: 2 lanes '
           f'from {TWO_LANES_FROM} envs, else 1.', low=0, high=65536)
    start: str = param('auto', 'auto: start the episodes once an agent is matched; on_reset: '
                               'only when the reset service is called (a launcher that must '
                               'first see a recorder matched with every node).',
                       choices=START_MODES)
    republish_period: float = param(
        0.5, 'Seconds without a valid action after which an awaited state is published again '
             '(recovers a lost message or a restarted agent); never sooner than 4 measured '
             'round trips, doubling per further attempt.', low=0.01, high=3600.0)
    max_republish_period: float = param(
        8.0, 'The longest wait between two republishes of one step (the doubling stops '
             'here).', low=0.01, high=86400.0)
    diagnostics_period: float = param(1.0, 'Seconds between diagnostics messages.',
                                      low=0.05, high=3600.0)
    exclusive_agent: bool = param(
        False, 'Serve only the first agent whose actions were accepted (its writer\'s DDS '
               'participant, whatever agent id its messages carry); actions of any other '
               'agent are refused (rejected_foreign) until it has been silent for '
               'agent_timeout.')
    agent_timeout: float = param(5.0, 'Seconds of silence after which an exclusive env serves '
                                      'another agent.', low=0.01, high=86400.0)
    require_writer_ids: bool = param(False, REQUIRE_DOC)
    lock_control: bool = param(
        False, 'Refuse every reset call, but the one that starts the episodes with start '
               'on_reset. Either way each call is logged at WARN and counted.')
    autostart: bool = param(True, AUTOSTART_DOC)

    def validate(self) -> None:
        if self.lanes > self.num_envs:
            raise ConfigError('lanes', f'{self.lanes} lanes for {self.num_envs} envs: at most '
                                       f'one lane per env')


class EnvNode(ManagedNode):
    """A managed node (rl_runtime.managed): configure builds the envs from the parameters;
    deactivated, it holds the agent's actions (no step, no republish) until activate."""

    def __init__(self):
        super().__init__('env_node')
        self.read_parameters()
        self.start_lifecycle(self.config.autostart)

    def read_parameters(self) -> None:
        # --- parameters (one block; validated here, and again at each configure) ---
        self.config, self.env_config = declare_configs(self, parameter_configs, managed=True)
        self.entry = entry_for(self.config.env_id)
        self.rebuild_parameters = built_parameters(EnvNodeConfig, self.entry.config_cls)

    def build(self) -> None:
        self.read_parameters()
        cfg = self.config
        self.writers_bound = writer_ids.require(self.get_logger(), cfg.require_writer_ids)

        self.env = self.entry.make_vector(self.env_config, cfg.num_envs)
        self.run_id = secrets.randbits(contract.RUN_ID_BITS)   # tells a restarted env apart
        self.info_fields = contract.STEP_INFO_FIELDS.get(self.entry.info_topic)
        self.server = EnvServer(
            self.env, cfg.seed, self.run_id, self.info_fields,
            RepublishPolicy(cfg.republish_period, max(cfg.max_republish_period,
                                                      cfg.republish_period)),
            cfg.exclusive_agent, cfg.agent_timeout,
            lanes=cfg.lanes or default_lanes(cfg.num_envs))
        self.observation_size = self.server.observation_size
        # Contract v3: an action of several values is several columns; one of non-integers
        # travels on continuous_action.
        self.action_size = int(getattr(self.env, 'action_size', 1))
        self.continuous = bool(getattr(self.env, 'continuous', False))
        self.action_topic = contract.TOPIC_CONTINUOUS_ACTION if self.continuous \
            else contract.TOPIC_ACTION
        self.reported = {}      # counters at the last diagnostics, for the summary line
        self.action_sizes = codec.stream_message_sizes(self.action_topic, cfg.num_envs,
                                                       self.action_size)
        self.model = self.entry.model(self.env) if self.entry.model else None

        # --- interfaces ---
        self.state_pub = self.create_publisher(
            Float64MultiArray, contract.TOPIC_STATE, contract.STREAM_QOS)
        self.reward_pub = self.create_publisher(
            Float64MultiArray, contract.TOPIC_REWARD, contract.STREAM_QOS)
        self.description_pub = self.create_publisher(
            String, contract.TOPIC_DESCRIPTION, contract.LATCHED_QOS)
        self.diagnostics_pub = self.create_publisher(
            DiagnosticArray, contract.TOPIC_DIAGNOSTICS, contract.MONITOR_QOS)
        # Per-step facts only the env knows (a bandit's true regret), for observers; with the
        # statistics' QoS, an observer that joins late still gets the last thousand steps.
        self.info_pub = self.create_publisher(
            Float64MultiArray, self.entry.info_topic, contract.STATS_QOS) \
            if self.entry.info_topic else None
        self.arm_values_pub = self.create_publisher(
            Float64MultiArray, contract.TOPIC_ARM_VALUES, contract.LATCHED_QOS) \
            if self.entry.has_arm_values else None
        self.arm_values_steps = 0
        # An action message longer than any of num_envs rows is refused before it is copied;
        # a participant flooding them is ignored by DDS, unless it reads this env's states
        # (an agent still answering a larger env it followed before must not be cut off).
        self.action_sub = create_hot_subscription(
            self, Float64MultiArray if self.continuous else Int64MultiArray, self.action_topic,
            self.held_while_inactive(self.on_action), contract.STREAM_READER_QOS,
            max_bytes=self.action_sizes[2], with_writer=True)
        # A v2 agent facing continuous actions sends Int64 ones on `action`: refused, counted
        # and named in the diagnostics (once a period), never silently ignored.
        self.integer_actions_refused = 0
        if self.continuous:
            self.integer_action_sub = self.create_subscription(
                Int64MultiArray, contract.TOPIC_ACTION, self.on_integer_action,
                contract.STREAM_READER_QOS)
        spare_participants(self, lambda prefix: prefix in graph_participants(
            self.get_subscriptions_info_by_topic(self.state_pub.topic_name)))
        self.reset_srv = self.create_service(Trigger, contract.SERVICE_RESET, self.on_reset)
        self.resets = ControlCalls('resets', 'reset called', cfg.lock_control,
                                   self.get_logger().warn)
        # One timer for everything periodic and slow (republishing, the live view's
        # positions): every timer wakes the executor, whose wait set costs milliseconds.
        self.watchdog = self.create_timer(min(0.1, cfg.republish_period / 2),
                                          self.on_watchdog)
        self.diagnostics_timer = self.create_timer(cfg.diagnostics_period,
                                                   self.publish_diagnostics)

        self.description = dict(
            self.entry.describe(self.env_config, self.env),
            node=self.get_fully_qualified_name(), run_id=self.run_id, seed=cfg.seed,
            num_envs=cfg.num_envs, lanes=self.server.lanes,
            observation_size=self.observation_size,
            autoreset='same_step', max_rows=cfg.num_envs, model=self.model is not None,
            action_topic=self.action_topic,
            fields={'state': list(contract.state_fields(self.observation_size)),
                    'reward': list(contract.REWARD_FIELDS),
                    'action': list(contract.action_fields(self.action_size))},
            header={'stream': list(contract.STREAM_HEADER_FIELDS),
                    'action': list(contract.ACTION_HEADER_FIELDS)},
            node_parameters=cfg.as_dict())
        self.description_pub.publish(codec.encode_description(self.description))
        self.publish_model()
        self.start_view()
        lanes = f' in {self.server.lanes} lanes' if self.server.lanes > 1 else ''
        waiting = 'waiting for an agent on' if cfg.start == 'auto' else \
            'start on the reset service; actions on'
        self.get_logger().info(
            f'serving {cfg.env_id} x{cfg.num_envs}{lanes} (seed {cfg.seed}, run '
            f'{self.run_id}); {waiting} {self.action_sub.topic_name}')

    def publish_model(self) -> None:
        """Latches the exact MDP once, if the env has one: a planner on any host needs nothing
        but ROS to plan."""
        if self.model is None:
            return
        self.model_pub = self.create_publisher(
            Float64MultiArray, contract.TOPIC_MODEL, contract.LATCHED_QOS)
        self.model_pub.publish(model_codec.encode_model(self.model, self.run_id))

    def start_view(self) -> None:
        """The live view (RViz, Foxglove): a grid env latches its map once and shows where
        its envs stand at most VIEW_MAX_RATE times a second, from a timer: never on the
        lock-step path, and nothing at all while nobody looks."""
        self.map_rows = self.description.get('map')
        self.positions_pub = None
        if not self.map_rows:
            return
        self.map_pub = self.create_publisher(OccupancyGrid, contract.TOPIC_MAP,
                                             contract.LATCHED_QOS)
        self.map_pub.publish(view_codec.encode_map(self.map_rows,
                                                   self.get_clock().now().to_msg()))
        self.positions_pub = self.create_publisher(MarkerArray, contract.TOPIC_ENV_MARKERS,
                                                   contract.VIEW_QOS)
        self.positions_seen = -1    # published from the watchdog (<= VIEW_MAX_RATE per second)

    def publish_positions(self) -> None:
        steps = self.server.counters['steps']
        if not self.server.started or steps == self.positions_seen \
                or self.positions_pub.get_subscription_count() == 0:
            return
        self.positions_seen = steps
        self.positions_pub.publish(view_codec.encode_env_markers(
            self.map_rows, self.server.observation[:, 0].astype(np.int64),
            self.get_clock().now().to_msg(),
            n_states=int(self.description['observation_space']['n'])))

    # --- the lock-step loop (hot path) --------------------------------------------------------

    def on_action(self, data: bytes, writer: bytes | None = None) -> None:
        empty, per_row, largest = self.action_sizes
        if not empty <= len(data) <= largest or (len(data) - empty) % per_row:
            # No action message of at most num_envs rows has this size: refused before it is
            # parsed, so a flood of garbage costs a length check per message.
            self.server.counters['rejected_malformed'] += 1
            return
        try:
            batch = codec.decode_continuous_action(data, self.config.num_envs,
                                                   self.action_size) if self.continuous \
                else codec.decode_action(data, self.config.num_envs, self.action_size)
        except codec.ContractError as exc:
            self.server.counters[f'rejected_{exc.reason}'] += 1
            return
        # The agent is its writer: with exclusive_agent, a rogue copying the agent's id from
        # its messages is another agent.
        self.publish(self.server.on_action(batch, participant(writer)))

    def on_integer_action(self, msg) -> None:
        self.server.counters['rejected_malformed'] += 1
        self.integer_actions_refused += 1

    def publish(self, outputs: list[StepOutput]) -> None:
        for out in outputs:
            self.publish_one(out)

    def publish_one(self, out: StepOutput) -> None:
        """Reward first, then the state it leads to; the agent pairs them by ids either way.
        Both are encoded before either is sent, so they go out back to back: the first publish
        wakes the readers, the second finds them awake, and costs a fraction of the first."""
        reward = None if out.reward is None else codec.encode_reward_raw(out.reward)
        state = codec.encode_state_raw(out.state)
        if reward is not None:
            self.reward_pub.publish(reward)
        self.state_pub.publish(state)
        if out.info is not None and self.info_pub is not None:
            self.info_pub.publish(codec.encode_step_info_raw(
                self.info_fields, out.info, self.run_id, out.state.batch))
        if self.arm_values_pub is not None:
            self.arm_values_steps += 1
            drifting = self.env_config.drift > 0 and \
                self.arm_values_steps % contract.ARM_VALUES_EVERY == 0
            if out.started is not None or drifting:
                self.arm_values_pub.publish(codec.encode_arm_values(self.env.theta))

    # --- start, recovery, reset (slow path) ------------------------------------------------

    def agent_matched(self) -> bool:
        return (self.state_pub.get_subscription_count() > 0
                and self.action_sub.get_publisher_count() > 0)

    def on_watchdog(self) -> None:
        if not self.active:
            return   # no start, no republish: the episodes wait where they are
        if self.positions_pub is not None:
            self.publish_positions()
        if not self.server.started:
            # Publishing before an agent is matched would drop the first state on the floor.
            if self.config.start == 'auto' and self.agent_matched():
                self.get_logger().info('agent matched; episodes started')
                self.publish(self.server.start())
            return
        if self.state_pub.get_subscription_count() == 0:
            return
        self.publish(self.server.stalled())

    def on_reset(self, request, response):
        first = not self.server.started
        starts = first and self.config.start == 'on_reset'   # what on_reset waits for
        refusal = None if starts else self.resets.refusal()
        if refusal is None:
            self.publish(self.server.reset())
        response.success = refusal is None
        response.message = f'refused: {refusal}' if refusal else \
            ('episodes started' if first else 'episodes restarted') + \
            f' on {self.config.num_envs} envs (run {self.run_id})'
        self.resets.called(response.success, response.message)
        return response

    def publish_diagnostics(self) -> None:
        counters = dict(self.server.counters, **self.resets.counters)
        self.resets.flush()
        publishers = self.action_sub.get_publisher_count()
        agents = self.server.take_agents_recent()
        hot = hot_path.stats(self)
        counters.update(run_id=self.run_id, action_publishers=publishers,
                        agents_answering=len(agents),
                        rtt_us=int(self.server.rtt * 1e6),
                        hot_messages=hot.messages, hot_busy_us=hot.busy_ns // 1000,
                        # Readers this node's stream writers have matched: a launcher starts
                        # the episodes once they match every reader of the graph.
                        matched_state=self.state_pub.get_subscription_count(),
                        matched_reward=self.reward_pub.get_subscription_count(),
                        # Dropped by the middleware unseen (a burst overflowed the history).
                        lost=sum(lost_messages(self.action_sub, None)),
                        # Flooding oversized actions: ignored by DDS from then on.
                        ignored_participants=ignored_participants(self))
        warnings = []
        refused = self.integer_actions_refused - self.reported.get('integer_actions', 0)
        counters['integer_actions'] = self.integer_actions_refused
        if refused:
            warnings.append(f'{refused} integer action messages on {contract.TOPIC_ACTION} '
                            f'refused: {self.config.env_id} takes continuous actions on '
                            f'{contract.TOPIC_CONTINUOUS_ACTION} (contract v3)')
        if publishers > 1 or len(agents) > 1:
            warnings.append(f'{max(publishers, len(agents))} agents publish actions to this env '
                            f'(one agent per env: the first valid action wins each step)')
        rejected = {k: v - self.reported.get(k, 0) for k, v in counters.items()
                    if k.startswith('rejected_') and v != self.reported.get(k, 0)}
        if rejected:
            # One summary line per period, never one per rejected message (a flood of
            # garbage must not cost a log call each).
            self.get_logger().warn('rejected actions since the last report: ' + ', '.join(
                f'{k[len("rejected_"):]} {v}' for k, v in sorted(rejected.items())))
        for warning in warnings:
            self.get_logger().warn(warning)
        self.reported = counters
        # WARN with a warning; otherwise the codec's rule (anything rejected or lost).
        # (the missing writer binding was logged at start-up: here in every message only)
        warnings += [] if self.writers_bound else [writer_ids.UNBOUND]
        level = DiagnosticStatus.WARN if warnings else None
        self.diagnostics_pub.publish(codec.encode_diagnostics(
            f'{self.get_fully_qualified_name()}: action input', counters,
            message='; '.join(warnings), stamp=self.get_clock().now().to_msg(), level=level))

    def close(self) -> None:
        if self.configured():   # its envs exist
            self.env.close()


def parameter_configs(values: dict) -> list:
    """The configs EnvNode declares for these parameter values: its own and its env's."""
    return [EnvNodeConfig, entry_for(chosen(values, EnvNodeConfig, 'env_id')).config_cls]


def main(args=None) -> int:
    return run_node(EnvNode, 'env_node', args, parameter_configs)


if __name__ == '__main__':
    raise SystemExit(main())
