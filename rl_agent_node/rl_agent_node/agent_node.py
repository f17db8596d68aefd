"""ROS 2 node running a tabular RL algorithm against an env node, learning only from ROS.

A thin adapter around the pure algorithms of ``rl_agent_node.algorithms``: it pairs every state
with the reward that led to it (by env index, episode id and step id), feeds transitions to the
algorithm and answers each state with an action for exactly that step.
"""
from __future__ import annotations

import os
from collections import deque
from dataclasses import dataclass

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray, Int64MultiArray, String

from rl_agent_node.algorithms import ALGORITHMS, DescriptionError, needs_model
from rl_msgs_py import codec, contract, model_codec
from rl_core.config import ConfigError, ValidatedConfig, param
from rl_runtime.node_main import run_node
from rl_runtime.ros_params import (apply_runtime_changes, declare_config,
                                   reject_unknown_parameters)

MODES = ('train', 'eval')


@dataclass(frozen=True)
class AgentNodeConfig(ValidatedConfig):
    algorithm: str = param('q_learning', 'Learning algorithm.', choices=tuple(ALGORITHMS))
    seed: int = param(0, 'Seed of the one random generator behind every choice the agent '
                         'makes (exploration, tie-breaking).', low=0, high=2**31 - 1)
    mode: str = param('train', 'train: explore and learn; eval: greedy, no learning. '
                               'May be switched while running.', choices=MODES, runtime=True)
    train_episodes: int = param(0, 'Switch to eval by itself after this many training '
                                   'episodes (0: train until told otherwise).',
                                low=0, high=10**9)
    stats_window: int = param(100, 'Episodes in the running success rate.', low=1, high=10**6)
    q_table_every: int = param(100, 'Training episodes between Q-table snapshots (0: only '
                                    'when the mode changes).', low=0, high=10**9)
    snapshot_period: float = param(
        0.0, 'Seconds between Q-table (and action count) snapshots while learning, for long '
             'episodes such as a bandit\'s T pulls (0: only per q_table_every episodes).',
        low=0.0, high=3600.0)
    load_path: str = param('', 'Q-table (.npz) to start from; empty starts fresh.')
    save_path: str = param('', 'Where to save the Q-table (.npz) when training ends and at '
                               'shutdown; empty saves nothing.')


class _EnvTrack:
    """What the agent knows of one environment's current episode."""

    def __init__(self):
        self.state = None        # (episode_id, step_id, observation) awaiting its reward
        self.reward = None       # (episode_id, step_id, reward, terminated, truncated)
        self.acted = None        # (episode_id, step_id, observation, action) last answered
        self.finished = None     # (episode_id, step_id) of the last terminal step handled
        self.episode_id = None   # episode whose statistics are being accumulated
        self.evaluation = False  # mode of that episode, fixed at its first step
        self.ret = 0.0
        self.length = 0


class AgentNode(Node):

    def __init__(self):
        super().__init__('agent_node')
        # --- parameters (one block; validated once here) ---
        self.config = declare_config(self, AgentNodeConfig)
        algo_config_cls, self.algo_factory = ALGORITHMS[self.config.algorithm]
        self.algo_config = declare_config(self, algo_config_cls)
        reject_unknown_parameters(self)
        if self.config.load_path and not os.path.isfile(self.config.load_path):
            raise ConfigError('load_path', f'no such file: {self.config.load_path}')
        self.add_on_set_parameters_callback(self.on_set_parameters)

        self.rng = np.random.default_rng(self.config.seed)
        self.algo = None
        self.algo_spaces = None      # (observation space, action space) the algo was built for
        self.description = None
        self.tracks: list[_EnvTrack] = []
        self.successes = deque(maxlen=self.config.stats_window)
        self.train_episodes_done = 0
        self.counters = {'transitions': 0, 'episodes': 0, 'actions': 0, 'resent': 0,
                         f'rejected_{codec.MALFORMED}': 0, f'rejected_{codec.OUT_OF_RANGE}': 0,
                         'unpaired_steps': 0, 'ignored_before_description': 0}

        self.action_pub = self.create_publisher(
            Int64MultiArray, contract.TOPIC_ACTION, contract.STREAM_QOS)
        self.stats_pub = self.create_publisher(
            Float64MultiArray, contract.TOPIC_EPISODE_STATS, contract.STATS_QOS)
        self.q_pub = self.create_publisher(
            Float64MultiArray, contract.TOPIC_Q_TABLE, contract.LATCHED_QOS)
        self.counts_pub = None   # created with an algorithm that counts its actions
        self.snapshot_transitions = -1   # transitions at the last periodic snapshot
        if self.config.snapshot_period > 0.0:
            self.create_timer(self.config.snapshot_period, self.on_snapshot_timer)
        self.diagnostics_pub = self.create_publisher(
            DiagnosticArray, contract.TOPIC_DIAGNOSTICS, contract.MONITOR_QOS)
        self.create_subscription(String, contract.TOPIC_DESCRIPTION, self.on_description,
                                 contract.LATCHED_QOS)
        # Planners build once both the description and the env's exact model have arrived.
        self.needs_model = needs_model(self.config.algorithm)
        self.model = None
        self.pending_description = None
        if self.needs_model:
            self.create_subscription(Float64MultiArray, contract.TOPIC_MODEL, self.on_model,
                                     contract.LATCHED_QOS)
        self.create_subscription(Float64MultiArray, contract.TOPIC_STATE, self.on_state,
                                 contract.STREAM_QOS)
        self.create_subscription(Float64MultiArray, contract.TOPIC_REWARD, self.on_reward,
                                 contract.STREAM_QOS)
        self.create_timer(1.0, self.publish_diagnostics)
        self.get_logger().info(f'{self.config.algorithm} agent (seed {self.config.seed}, '
                               f'mode {self.config.mode}); waiting for the env description')

    # --- parameters at runtime ------------------------------------------------------------

    def on_set_parameters(self, parameters):
        result, node_cfg = apply_runtime_changes(self.config, parameters)
        if not result.successful:
            return result
        result, algo_cfg = apply_runtime_changes(self.algo_config, parameters)
        if not result.successful:
            return result
        if node_cfg.mode != self.config.mode:
            self.get_logger().info(f'mode {self.config.mode} -> {node_cfg.mode}')
            self.successes.clear()
        self.config, self.algo_config = node_cfg, algo_cfg
        if self.algo is not None:
            self.algo.config = algo_cfg
            if any(p.name == 'epsilon' for p in parameters):
                self.algo.epsilon = algo_cfg.epsilon  # restart the decay from the new value
            self.publish_q_table()
        return result

    @property
    def evaluating(self) -> bool:
        return self.config.mode == 'eval'

    # --- the env's description --------------------------------------------------------------

    def on_description(self, msg: String) -> None:
        try:
            description = codec.decode_description(msg)
        except codec.ContractError as exc:
            self.count_rejected(exc.reason, f'description: {exc.detail}')
            return
        if self.description is not None and description.get('run_id') == \
                self.description.get('run_id'):
            return
        if self.needs_model and self.model is None:
            self.pending_description = msg
            return
        restarted = self.description is not None
        spaces = (description.get('observation_space'), description.get('action_space'))
        if self.algo is not None and spaces != self.algo_spaces:
            # Our table was learned for other spaces: serving this env would be nonsense.
            self.get_logger().error(
                f'the env restarted with other spaces ({description.get("observation_space")},'
                f' {description.get("action_space")}); restart the agent to learn it afresh')
            self.description = None
            return
        self.description = description
        # A restarted env's states may overtake its description and are already being served
        # (a new episode starts at step 0 whatever came before), so tracks are kept.
        num_envs = int(description.get('num_envs', 1))
        if len(self.tracks) != num_envs:
            self.tracks = [_EnvTrack() for _ in range(num_envs)]
        if self.algo is None:
            try:
                self.algo = self.algo_factory(self.algo_config, description, self.rng,
                                              **({'model': self.model} if self.needs_model
                                                 else {}))
            except DescriptionError as exc:
                self.get_logger().error(str(exc))
                self.description = None
                return
            self.algo_spaces = spaces
            if getattr(self.algo, 'counts', None) is not None:
                self.counts_pub = self.create_publisher(
                    Int64MultiArray, contract.TOPIC_ACTION_COUNTS, contract.LATCHED_QOS)
            if self.config.load_path:
                try:
                    self.algo.load(self.config.load_path)
                except (OSError, ValueError, KeyError) as exc:
                    raise ConfigError('load_path', str(exc)) from None  # stops the node
                self.get_logger().info(f'loaded {self.config.load_path}')
            if self.needs_model:
                self.get_logger().info(self.algo.summary())
                self.publish_q_table()
        self.get_logger().info(
            f'{"env restarted" if restarted else "env found"}: {description.get("env_id")} '
            f'x{len(self.tracks)} (run {description.get("run_id")})')

    def on_model(self, msg: Float64MultiArray) -> None:
        if self.model is not None:
            return
        try:
            self.model = model_codec.decode_model(msg)
        except codec.ContractError as exc:
            self.count_rejected(exc.reason, f'model: {exc.detail}')
            return
        self.get_logger().info(f'model received: {self.model.n_states} states x '
                               f'{self.model.n_actions} actions')
        if self.pending_description is not None:
            self.on_description(self.pending_description)

    # --- pairing states with rewards ----------------------------------------------------------

    def on_state(self, msg: Float64MultiArray) -> None:
        if self.description is None:
            self.counters['ignored_before_description'] += 1
            return
        try:
            batch = codec.decode_state(msg, int(self.description.get('observation_size', 1)))
        except codec.ContractError as exc:
            self.count_rejected(exc.reason, f'state: {exc.detail}')
            return
        ready = []
        n_states = self.description['observation_space'].get('n')
        for i, ep, k, obs in zip(batch.env_index.tolist(), batch.episode_id.tolist(),
                                 batch.step_id.tolist(), batch.observation):
            track = self.track(i)
            if track is None:
                continue
            if n_states is not None and not (0 <= obs[0] < n_states and obs[0] == int(obs[0])):
                self.count_rejected(codec.OUT_OF_RANGE, f'state: observation {obs[0]:g} is '
                                                        f'not one of {n_states} states')
                continue
            track.state = (ep, k, obs)
            if k == 0 or (track.reward is not None and track.reward[:2] == (ep, k)):
                ready.append(i)
        self.advance(ready)

    def on_reward(self, msg: Float64MultiArray) -> None:
        if self.description is None:
            self.counters['ignored_before_description'] += 1
            return
        try:
            batch = codec.decode_reward(msg)
        except codec.ContractError as exc:
            self.count_rejected(exc.reason, f'reward: {exc.detail}')
            return
        ready = []
        for i, ep, k, r, term, trunc in zip(
                batch.env_index.tolist(), batch.episode_id.tolist(), batch.step_id.tolist(),
                batch.reward.tolist(), batch.terminated.tolist(), batch.truncated.tolist()):
            track = self.track(i)
            if track is None:
                continue
            if k == 0:
                self.count_rejected(codec.OUT_OF_RANGE, 'reward for step 0')
                continue
            track.reward = (ep, k, r, term, trunc)
            if track.state is not None and track.state[:2] == (ep, k):
                ready.append(i)
        self.advance(ready)

    def track(self, i: int):
        if i >= len(self.tracks):
            self.count_rejected(codec.OUT_OF_RANGE, f'env_index {i} >= {len(self.tracks)}')
            return None
        return self.tracks[i]

    # --- learning and acting ------------------------------------------------------------------

    def advance(self, ready: list[int]) -> None:
        rows, finished = [], []
        for i in ready:
            track = self.tracks[i]
            ep, k, obs = track.state
            state = int(obs[0])
            if track.acted is not None and track.acted[:2] == (ep, k):
                # The env published this step again (lost action, or we restarted): answer the
                # same way, learn nothing twice.
                self.counters['resent'] += 1
                rows.append((i, ep, k, track.acted[3]))
                continue
            if track.finished == (ep, k):
                continue
            if k == 0:
                track.episode_id, track.evaluation = ep, self.evaluating
                track.ret, track.length = 0.0, 0
            else:
                _, _, reward, terminated, truncated = track.reward
                prev = track.acted
                if prev is not None and prev[:2] == (ep, k - 1):
                    if not self.evaluating:
                        self.algo.update(int(prev[2][0]), prev[3], reward, state, terminated)
                    self.counters['transitions'] += 1
                    if track.episode_id == ep:
                        track.ret += reward
                        track.length += 1
                else:
                    self.counters['unpaired_steps'] += 1  # e.g. joined mid-episode
                if terminated or truncated:
                    track.finished = (ep, k)
                    track.acted = None
                    if track.episode_id == ep:
                        finished.append((i, track))
                    continue
            action = self.algo.select_action(state, explore=not self.evaluating)
            track.acted = (ep, k, obs, action)
            rows.append((i, ep, k, action))
        if rows:
            i, ep, k, a = zip(*rows)
            self.action_pub.publish(codec.encode_action(codec.make_action_batch(i, ep, k, a)))
            self.counters['actions'] += len(rows)
        if finished:
            self.finish_episodes(finished)

    def finish_episodes(self, finished) -> None:
        stats = []
        for i, track in finished:
            success = track.ret > 0.0
            self.successes.append(success)
            self.counters['episodes'] += 1
            if not track.evaluation:
                self.algo.end_episode()
                self.train_episodes_done += 1
            epsilon = getattr(self.algo, 'epsilon', None)
            stats.append({'env_index': i, 'episode_id': track.episode_id, 'return': track.ret,
                          'length': track.length,
                          'success_rate': float(np.mean(self.successes)),
                          'evaluation': track.evaluation,
                          'epsilon': 0.0 if track.evaluation or epsilon is None else epsilon})
            track.episode_id = None
            if not track.evaluation:
                self.after_training_episode()
        self.stats_pub.publish(codec.encode_episode_stats(stats))

    def after_training_episode(self) -> None:
        done = self.train_episodes_done
        if self.config.q_table_every and done % self.config.q_table_every == 0:
            self.publish_q_table()
        if self.config.train_episodes and done == self.config.train_episodes \
                and not self.evaluating:
            self.get_logger().info(f'{done} training episodes done; switching to eval')
            self.set_parameters([Parameter('mode', value='eval')])
            self.save()

    # --- outputs ------------------------------------------------------------------------------

    def publish_q_table(self) -> None:
        if self.algo is not None:
            self.q_pub.publish(codec.encode_q_table(self.algo.q))
            if self.counts_pub is not None:
                self.counts_pub.publish(codec.encode_action_counts(self.algo.counts))

    def on_snapshot_timer(self) -> None:
        if self.counters['transitions'] != self.snapshot_transitions:
            self.snapshot_transitions = self.counters['transitions']
            self.publish_q_table()

    def count_rejected(self, reason: str, detail: str) -> None:
        self.counters[f'rejected_{reason}'] += 1
        self.get_logger().warn(f'rejected {detail}', throttle_duration_sec=1.0)

    def publish_diagnostics(self) -> None:
        self.diagnostics_pub.publish(codec.encode_diagnostics(
            f'{self.get_fully_qualified_name()}: env input', self.config.algorithm,
            self.counters, stamp=self.get_clock().now().to_msg()))

    def save(self) -> None:
        if self.config.save_path and self.algo is not None:
            self.algo.save(self.config.save_path)
            self.get_logger().info(f'saved Q-table to {self.config.save_path}')

    def close(self) -> None:
        self.save()


def main(args=None) -> int:
    return run_node(AgentNode, 'agent_node', args)


if __name__ == '__main__':
    raise SystemExit(main())
