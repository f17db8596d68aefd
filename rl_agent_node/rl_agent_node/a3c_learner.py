"""ROS 2 node: the A3C learner. Applies the workers' gradients in the order they arrive and
publishes the parameters, latched and versioned, for the workers to act with.

    ros2 run rl_agent_node a3c_learner --ros-args -r __ns:=/a3c -p save_path:=a3c.npz

A thin adapter over :class:`rl_agent_node.a3c.ActorCriticLearner`: gradients are taken as
bytes on the hot path, decoded (``a3c_codec``) and applied one optimizer step each; every
``publish_every`` updates (and at the latest ``publish_period`` after an unpublished one) the
parameters go out on the latched ``a3c_parameters``. A gradient that is malformed, of the
wrong shape, non-finite, huge, from a version the learner never had, or (``max_staleness``)
too old is refused and counted by reason on diagnostics, never logged per message. The
staleness of every applied gradient (learner version minus the gradient's) is counted too.
Workers come and go: none is waited for. A worker is its writer's participant, and its
gradients are bounded (``rl_agent_node.gradient_intake``): one above ``max_grad_norm``, the
workers' own clip, is refused (``rejected_clip``, logged at WARN once per worker) with
``refuse_unclipped_gradients`` (the default), else scaled down to it.
"""
from __future__ import annotations

import secrets
import time
from dataclasses import dataclass

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

from rl_agent_node.a3c import ActorCriticLearner, Gradient, GradientRejected
from rl_agent_node.actor_critic import ActorCriticConfig, flatten, unflatten
from rl_agent_node.gradient_intake import GradientIntake
from rl_core.checkpoint import CheckpointError, SaveFailures
from rl_core.checkpoint_config import CheckpointConfig
from rl_core.config import ConfigError, param
from rl_msgs_py import a3c_codec, codec, contract
from rl_msgs_py.codec import ContractError
from rl_runtime.hot_path import create_hot_subscription
from rl_runtime.node_main import run_node
from rl_runtime.ros_params import declare_configs
from rl_runtime.writer_ids import participant

# Every refusal the learner counts (diagnostics rejected_<reason>, all present from the start).
REJECTION_KINDS = ('malformed', 'shape', 'non_finite', 'norm', 'version', 'stale',
                   'transitions', 'worker', 'rate', 'drift', 'clip')
# A worker counts as active while its last gradient is younger than this (seconds).
ACTIVE_WINDOW = 5.0


@dataclass(frozen=True)
class A3CLearnerConfig(CheckpointConfig):
    seed: int = param(0, 'Seed of the initial parameters.', low=0, high=2**31 - 1)
    n_states: int = param(16, 'The network\'s input width: the states of the env the workers '
                              'serve (inputs one_hot; FrozenLake 4x4: 16), or the reals of its '
                              'Box observation (inputs vector; CartPole-v1: 4).',
                          low=1, high=10**6)
    n_actions: int = param(4, 'Actions of the env the workers serve.', low=1, high=10**4)
    publish_every: int = param(1, 'Applied gradients between two parameters messages.',
                               low=1, high=10**6)
    publish_period: float = param(0.2, 'Seconds after which updates not yet published go '
                                       'out anyway (fewer than publish_every since the last).',
                                  low=0.01, high=3600.0)
    diagnostics_period: float = param(1.0, 'Seconds between diagnostics messages.',
                                      low=0.05, high=3600.0)
    checkpoint_every: int = param(0, 'Applied gradients between checkpoints (0: none).',
                                  low=0, high=10**9)
    refuse_unclipped_gradients: bool = param(
        True, 'Refuse a gradient whose global norm is above max_grad_norm (the workers\' '
              'clip, which every worker applies to what it sends: workers and learner share '
              'max_grad_norm), counted as rejected_clip; false: scale it down to that norm.')


def staleness_percentile(histogram: dict[int, int], fraction: float) -> int:
    """The smallest staleness at or below which ``fraction`` of the applied gradients lie."""
    total = sum(histogram.values())
    running = 0
    for lag in sorted(histogram):
        running += histogram[lag]
        if running >= fraction * total:
            return lag
    return 0


class A3CLearnerNode(Node):

    def __init__(self):
        super().__init__('a3c_learner')
        # --- parameters (one block; validated once here) ---
        self.config, self.algo_config = declare_configs(self, parameter_configs)
        c = self.config
        self.learner = ActorCriticLearner(self.algo_config, c.n_states, c.n_actions, c.seed)
        self.intake = GradientIntake(max_norm=self.algo_config.max_grad_norm,
                                     refuse_above_clip=c.refuse_unclipped_gradients)
        self.start_from_checkpoint()
        self.learner_id = secrets.randbits(contract.RUN_ID_BITS)
        self.counters = {'gradients_received': 0, 'gradients_applied': 0,
                         'parameters_published': 0}
        self.workers: dict[int, float] = {}     # worker id -> monotonic time of its last
        self.published_version = -1
        self.checkpoint_version = self.learner.version
        self.checkpoint_due = False
        self.checkpoint_failures = SaveFailures(self.get_logger())
        self.started = time.monotonic()

        self.parameters_pub = self.create_publisher(
            Float64MultiArray, contract.TOPIC_A3C_PARAMETERS, contract.LATCHED_QOS)
        self.diagnostics_pub = self.create_publisher(
            DiagnosticArray, contract.TOPIC_DIAGNOSTICS, contract.MONITOR_QOS)
        create_hot_subscription(self, Float64MultiArray, contract.TOPIC_A3C_GRADIENTS,
                                self.on_gradient, contract.STREAM_QOS, with_writer=True)
        self.create_timer(c.publish_period, self.on_publish_timer)
        self.create_timer(c.diagnostics_period, self.publish_diagnostics)
        if c.checkpoint_period > 0.0:
            self.create_timer(c.checkpoint_period, self.request_checkpoint)
        self.create_timer(0.2, self.on_housekeeping)
        self.publish_parameters()
        self.get_logger().info(
            f'A3C learner for {self.learner.network.describe()} (version '
            f'{self.learner.version}, {flatten(self.learner.params).size} parameters); '
            f'gradients on {self.resolve_topic_name(contract.TOPIC_A3C_GRADIENTS)}')

    # --- checkpoints ------------------------------------------------------------------------

    def start_from_checkpoint(self) -> None:
        start = self.config.start_path()
        if start is None:
            return
        path, name = start
        try:
            self.learner.load(path)
        except CheckpointError as exc:
            raise ConfigError(name, str(exc)) from None
        self.get_logger().info(f'started from {path} (version {self.learner.version})')

    def save_checkpoint(self, why: str) -> None:
        if not self.config.save_path:
            return
        self.checkpoint_version = self.learner.version   # due again after checkpoint_every
        if not self.checkpoint_failures.attempt(
                self.config.save_path, lambda: self.learner.save(self.config.save_path)):
            return
        self.get_logger().info(f'checkpoint ({why}): {self.config.save_path} at version '
                               f'{self.learner.version}')

    def request_checkpoint(self) -> None:
        self.checkpoint_due = True

    # --- the hot path -------------------------------------------------------------------------

    def on_gradient(self, data: bytes, writer: bytes | None = None) -> None:
        self.counters['gradients_received'] += 1
        learner = self.learner
        try:
            message = a3c_codec.decode_gradient(data)
        except ContractError:
            learner.reject('malformed')
            return
        vector = message.vector
        try:
            arrays = unflatten(vector, learner.shapes)
        except ValueError:
            arrays = None                   # refused as 'shape' below
        if arrays is not None and learner.check(Gradient(message.version, arrays,
                                                         message.transitions)) is None:
            # A valid gradient: its worker's share and weight bounded (gradient_intake).
            refusal, scale = self.intake.admit(participant(writer), message.worker_id,
                                               vector, time.monotonic())
            if refusal is not None:
                learner.reject(refusal)
                if refusal == 'clip' and self.intake.first_refusal:
                    self.get_logger().warning(
                        f'worker {message.worker_id}: refusing its gradients above '
                        f'max_grad_norm {self.algo_config.max_grad_norm:g} (global norm '
                        f'{float(np.linalg.norm(vector)):.6g}): a worker clips what it '
                        'sends to max_grad_norm, so this is a foreign or misconfigured one')
                return
            vector = vector * scale
        try:
            learner.apply_flat(message.version, message.transitions, vector)
        except GradientRejected:
            return                          # counted by kind in learner.rejected
        if message.worker_id not in self.workers:
            self.get_logger().info(f'worker {message.worker_id} joined at version '
                                   f'{learner.version}')
        self.workers[message.worker_id] = time.monotonic()
        self.counters['gradients_applied'] += 1
        if learner.version - max(self.published_version, 0) >= self.config.publish_every:
            self.publish_parameters()
        every = self.config.checkpoint_every
        if every and learner.version - self.checkpoint_version >= every:
            self.checkpoint_due = True

    def publish_parameters(self) -> None:
        arrays, version = self.learner.parameters()
        self.parameters_pub.publish(a3c_codec.encode_parameters(version, self.learner_id,
                                                                flatten(arrays)))
        self.published_version = version
        self.counters['parameters_published'] += 1

    # --- slow path ------------------------------------------------------------------------------

    def on_publish_timer(self) -> None:
        if self.learner.version != self.published_version:
            self.publish_parameters()

    def on_housekeeping(self) -> None:
        if self.checkpoint_due:
            self.checkpoint_due = False
            self.save_checkpoint('periodic')

    def diagnostics_values(self) -> tuple[dict, str]:
        learner = self.learner
        staleness = learner.staleness()
        now = time.monotonic()
        counters = dict(self.counters)
        counters['checkpoint_failures'] = self.checkpoint_failures.count
        counters.update(
            version=learner.version, transitions_applied=learner.transitions,
            workers_seen=len(self.workers),
            gradients_scaled=self.intake.counters['scaled_norm'],
            workers_active=sum(now - t < ACTIVE_WINDOW for t in self.workers.values()),
            staleness_max=staleness['max'],
            staleness_p50=staleness_percentile(staleness['histogram'], 0.5),
            staleness_p90=staleness_percentile(staleness['histogram'], 0.9),
            **{f'rejected_{kind}': learner.rejected.get(kind.replace('_', '-'), 0)
               for kind in REJECTION_KINDS})
        # Not whole numbers: readable on the topic, skipped by decode_diagnostics.
        counters['staleness_mean'] = f'{staleness["mean"]:.3f}'
        rate = counters['gradients_applied'] / max(now - self.started, 1e-9)
        counters['updates_per_s'] = f'{rate:.1f}'
        rejected = sum(v for k, v in counters.items() if k.startswith('rejected_'))
        message = f'{rejected} gradients rejected' if rejected else 'ok'
        return counters, message

    def publish_diagnostics(self) -> None:
        counters, message = self.diagnostics_values()
        self.diagnostics_pub.publish(codec.encode_diagnostics(
            f'{self.get_fully_qualified_name()}: gradients', counters,
            message=message, stamp=self.get_clock().now().to_msg()))

    def close(self) -> None:
        self.save_checkpoint('shutdown')


def parameter_configs(values: dict) -> list:
    """The configs A3CLearnerNode declares: its own and the actor-critic's."""
    return [A3CLearnerConfig, ActorCriticConfig]


def main(args=None) -> int:
    return run_node(A3CLearnerNode, 'a3c_learner', args, parameter_configs)


if __name__ == '__main__':
    raise SystemExit(main())
