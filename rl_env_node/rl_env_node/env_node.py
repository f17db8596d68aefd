"""ROS 2 node serving Gymnasium environments over the rl_msgs_py contract.

A thin adapter: the environments are plain Gymnasium envs (``rl_env_node.envs``); this node
only turns valid actions into ``env.step`` calls and results into messages.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray, Int64MultiArray, String
from std_srvs.srv import Trigger

from rl_env_node.envs.registry import ENVIRONMENTS, STEP_INFO_TOPICS, TABULAR_MODELS
from rl_msgs_py import codec, contract, model_codec
from rl_core.config import ValidatedConfig, param
from rl_runtime.node_main import run_node
from rl_runtime.ros_params import declare_config, reject_unknown_parameters

REJECTION_REASONS = (codec.MALFORMED, codec.OUT_OF_RANGE, 'stale', 'duplicate')


@dataclass(frozen=True)
class EnvNodeConfig(ValidatedConfig):
    env_id: str = param('FrozenLake-v1', 'Environment to serve.', choices=tuple(ENVIRONMENTS))
    seed: int = param(0, 'Seed of the first reset; environment i is seeded with seed + i.',
                      low=0, high=2**31 - 1)
    num_envs: int = param(1, 'Environments served side by side, one row each per message.',
                          low=1, high=4096)
    republish_period: float = param(
        0.5, 'Seconds without a valid action after which the current state is published '
             'again (recovers a lost message or a restarted agent).', low=0.01, high=3600.0)
    diagnostics_period: float = param(1.0, 'Seconds between diagnostics messages.',
                                      low=0.05, high=3600.0)


class _Slot:
    """One environment and where its episode stands."""

    def __init__(self, index: int, env, seed: int):
        self.index = index
        self.env = env
        self.seed = seed
        self.episode_id = -1
        self.step_id = 0
        self.observation = None
        self.last_reward = None        # (reward, terminated, truncated) that led to step_id
        self.last_applied = None       # (episode_id, step_id) of the last accepted action
        self.last_publish = 0.0        # monotonic time its state was last published
        self.last_info = None          # the step info of the move into step_id

    def reset(self, seed: int | None) -> None:
        self.observation, _ = self.env.reset(seed=seed)
        self.episode_id += 1
        self.step_id = 0
        self.last_reward = None


class EnvNode(Node):

    def __init__(self):
        super().__init__('env_node')
        # --- parameters (one block; validated once here) ---
        self.config = declare_config(self, EnvNodeConfig)
        config_cls, make_env, describe = ENVIRONMENTS[self.config.env_id]
        self.env_config = declare_config(self, config_cls)
        reject_unknown_parameters(self)

        self.slots = [_Slot(i, make_env(self.env_config), self.config.seed + i)
                      for i in range(self.config.num_envs)]
        first = self.slots[0].env
        self.action_space = first.action_space
        self.observation_size = int(np.prod(first.observation_space.shape or (1,)))
        self.counters = {'accepted': 0, 'steps': 0, 'episodes': 0, 'republished': 0,
                         **{f'rejected_{r}': 0 for r in REJECTION_REASONS}}
        self.started = False
        self.run_id = f'{os.getpid():x}-{time.time_ns():x}'  # tells agents a restarted env apart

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
        info_topic = STEP_INFO_TOPICS.get(self.config.env_id)
        self.info_fields = contract.STEP_INFO_FIELDS[info_topic] if info_topic else None
        self.info_pub = self.create_publisher(
            Float64MultiArray, info_topic, contract.STATS_QOS) if info_topic else None
        self.action_sub = self.create_subscription(
            Int64MultiArray, contract.TOPIC_ACTION, self.on_action, contract.STREAM_QOS)
        self.reset_srv = self.create_service(Trigger, contract.SERVICE_RESET, self.on_reset)
        self.watchdog = self.create_timer(min(0.05, self.config.republish_period / 2),
                                          self.on_watchdog)
        self.diagnostics_timer = self.create_timer(self.config.diagnostics_period,
                                                   self.publish_diagnostics)

        self.description = dict(
            describe(self.env_config, first), node=self.get_fully_qualified_name(),
            run_id=self.run_id, seed=self.config.seed, num_envs=self.config.num_envs,
            observation_size=self.observation_size,
            fields={'state': list(contract.state_fields(self.observation_size)),
                    'reward': list(contract.REWARD_FIELDS),
                    'action': list(contract.ACTION_FIELDS)},
            node_parameters=self.config.as_dict())
        self.description_pub.publish(codec.encode_description(self.description))
        self.publish_model(first)
        self.get_logger().info(
            f'serving {self.config.env_id} x{self.config.num_envs} (seed {self.config.seed}); '
            f'waiting for an agent on {self.action_sub.topic_name}')

    def publish_model(self, env) -> None:
        """Latches the exact MDP once, if the env has one: a planner on any host needs nothing
        but ROS to plan."""
        model_of = TABULAR_MODELS.get(self.config.env_id)
        if model_of is None:
            return
        self.model_pub = self.create_publisher(
            Float64MultiArray, contract.TOPIC_MODEL, contract.LATCHED_QOS)
        self.model_pub.publish(model_codec.encode_model(model_of(env)))

    # --- the lock-step loop ---------------------------------------------------------------

    def on_action(self, msg: Int64MultiArray) -> None:
        try:
            batch = codec.decode_action(msg)
        except codec.ContractError as exc:
            self.reject(exc.reason, exc.detail)
            return
        if not self.started:
            self.reject('stale', 'no episode has started yet')
            return
        stepped, ended = [], []
        for i, ep, k, action in zip(batch.env_index.tolist(), batch.episode_id.tolist(),
                                    batch.step_id.tolist(), batch.action.tolist()):
            if i >= len(self.slots):
                self.reject(codec.OUT_OF_RANGE, f'env_index {i} >= num_envs {len(self.slots)}')
                continue
            slot = self.slots[i]
            if (ep, k) != (slot.episode_id, slot.step_id):
                reason = 'duplicate' if (ep, k) == slot.last_applied else 'stale'
                self.reject(reason, f'env {i}: action for episode {ep} step {k}, expected '
                                    f'episode {slot.episode_id} step {slot.step_id}')
                continue
            if not self.action_space.contains(np.int64(action)):
                self.reject(codec.OUT_OF_RANGE, f'env {i}: action {action} not in '
                                                f'{self.action_space}')
                continue
            observation, reward, terminated, truncated, info = slot.env.step(int(action))
            self.counters['accepted'] += 1
            self.counters['steps'] += 1
            slot.last_applied = (ep, k)
            slot.observation = observation
            slot.step_id += 1
            slot.last_reward = (float(reward), bool(terminated), bool(truncated))
            slot.last_info = info
            stepped.append(slot)
            if terminated or truncated:
                ended.append(slot)
        if not stepped:
            return
        self.publish_step(stepped)
        self.publish_step_info(stepped)
        if ended:
            for slot in ended:
                slot.reset(seed=None)
                self.counters['episodes'] += 1
            self.publish_states(ended)

    def publish_step(self, slots) -> None:
        """Reward first, then the state it leads to; the agent pairs them by id either way."""
        self.reward_pub.publish(codec.encode_reward(codec.make_reward_batch(
            [s.index for s in slots], [s.episode_id for s in slots], [s.step_id for s in slots],
            [s.last_reward[0] for s in slots], [s.last_reward[1] for s in slots],
            [s.last_reward[2] for s in slots])))
        self.publish_states(slots)

    def publish_step_info(self, slots) -> None:
        """Once per step (never republished): the header, then the info keys' values."""
        if self.info_pub is not None:
            self.info_pub.publish(codec.encode_step_info(self.info_fields, [
                [s.index, s.episode_id, s.step_id] + [float(s.last_info[k])
                                                      for k in self.info_fields[3:]]
                for s in slots]))

    def publish_states(self, slots) -> None:
        self.state_pub.publish(codec.encode_state(codec.make_state_batch(
            [s.index for s in slots], [s.episode_id for s in slots], [s.step_id for s in slots],
            [np.asarray(s.observation, dtype=np.float64).ravel() for s in slots])))
        now = time.monotonic()
        for s in slots:
            s.last_publish = now

    def reject(self, reason: str, detail: str) -> None:
        self.counters[f'rejected_{reason}'] += 1
        self.get_logger().warn(f'rejected action ({reason}): {detail}',
                               throttle_duration_sec=1.0)

    # --- start, recovery, reset -----------------------------------------------------------

    def agent_matched(self) -> bool:
        return (self.state_pub.get_subscription_count() > 0
                and self.action_sub.get_publisher_count() > 0)

    def on_watchdog(self) -> None:
        if not self.started:
            # Publishing before an agent is matched would drop the first state on the floor.
            if self.agent_matched():
                self.start_episodes()
            return
        if self.state_pub.get_subscription_count() == 0:
            return
        deadline = time.monotonic() - self.config.republish_period
        waiting = [s for s in self.slots if s.last_publish < deadline]
        if waiting:
            self.counters['republished'] += len(waiting)
            stepped = [s for s in waiting if s.step_id > 0]
            if stepped:
                self.publish_step(stepped)
            fresh = [s for s in waiting if s.step_id == 0]
            if fresh:
                self.publish_states(fresh)

    def start_episodes(self) -> None:
        for slot in self.slots:
            slot.reset(seed=slot.seed if not self.started else None)
        self.started = True
        self.get_logger().info('agent matched; episodes started')
        self.publish_states(self.slots)

    def on_reset(self, request, response):
        for slot in self.slots:
            slot.reset(seed=None if self.started else slot.seed)
        self.started = True
        self.publish_states(self.slots)
        response.success = True
        response.message = 'episodes restarted: ' + ', '.join(
            f'env {i} episode {s.episode_id}' for i, s in enumerate(self.slots))
        return response

    def publish_diagnostics(self) -> None:
        self.diagnostics_pub.publish(codec.encode_diagnostics(
            f'{self.get_fully_qualified_name()}: action input', self.config.env_id,
            self.counters, stamp=self.get_clock().now().to_msg()))

    def close(self) -> None:
        for slot in self.slots:
            slot.env.close()


def main(args=None) -> int:
    return run_node(EnvNode, 'env_node', args)


if __name__ == '__main__':
    raise SystemExit(main())
