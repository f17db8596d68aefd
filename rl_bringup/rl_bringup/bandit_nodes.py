"""Bandit runs through the nodes: an env node and an agent node as processes, watched over ROS.

The demo, the experiments and the tests start ``env_node`` (``env_id: Bandit-v0``) and
``agent_node`` exactly as ``ros2 run`` would, and follow the run from outside on the env's
``regret`` topic, the agent's ``action`` stream and its ``q_table`` / ``action_counts``
snapshots. rclpy must be initialised by the caller (with its ROS_DOMAIN_ID).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from std_msgs.msg import Float64MultiArray, Int64MultiArray

from rl_msgs_py import codec, contract
from rl_runtime.launching import Launch, NodeExited as NodeFailed  # noqa: F401 (API)
from rl_runtime.hot_path import create_hot_subscription
from rl_runtime.monitor import RunMonitor
from rl_runtime.run_launch import start_run, wait_matched


class BanditMonitor(RunMonitor):
    """The run monitor plus what a bandit run shows: per-step regret (env), actions and
    action counts (agent), for episode ``episode`` of env 0."""

    def __init__(self, namespace: str = '/', name: str = 'bandit_monitor', episode: int = 0,
                 record_actions: bool = False):
        super().__init__(namespace=namespace, name=name)
        self.episode = episode
        self.regret: dict[int, tuple[float, float, bool]] = {}   # step -> (Δ, sum, optimal)
        self.actions: dict[int, int] = {}                        # step -> arm
        self.counts = None
        # A row per pull, thousands a second: taken as bytes, all that waits per wake-up.
        self.regret_sub = create_hot_subscription(
            self, Float64MultiArray, contract.TOPIC_REGRET, self._on_regret, contract.STATS_QOS)
        # Optional: it doubles the messages handled per pull. An observer that falls behind
        # loses messages (both topics keep a bounded history), and the regret rows already
        # name the arm pulled whenever the arms' values are distinct.
        self.action_sub = create_hot_subscription(
            self, Int64MultiArray, contract.TOPIC_ACTION, self._on_action,
            contract.STREAM_QOS) if record_actions else None
        self.create_subscription(Int64MultiArray, contract.TOPIC_ACTION_COUNTS,
                                 self._on_counts, contract.LATCHED_QOS)

    def _on_regret(self, msg):
        b = codec.decode_regret(msg)
        for i, ep, k, d, s, o in zip(b.env_index, b.episode_id, b.step_id, b.expected_regret,
                                     b.cumulative_regret, b.optimal):
            if i == 0 and ep == self.episode:
                self.regret[int(k)] = (float(d), float(s), bool(o))

    def _on_action(self, msg):
        b = codec.decode_action(msg)
        for i, ep, k, a in zip(b.env_index, b.episode_id, b.step_id, b.action):
            if i == 0 and ep == self.episode:
                self.actions[int(k)] = int(a)

    def _on_counts(self, msg):
        self.counts = codec.decode_action_counts(msg)[0]

    # --- queries ----------------------------------------------------------------------------

    def pulls(self) -> int:
        return max(self.regret, default=0)

    def cumulative_regret(self) -> float:
        return self.regret[self.pulls()][1] if self.regret else 0.0

    def episode_finished(self) -> bool:
        """The agent's statistics of the episode are in (it has learned from every pull)."""
        return any(e['env_index'] == 0 and e['episode_id'] == self.episode
                   and not e['evaluation'] for e in self.episodes)

    def optimal_share(self) -> float:
        return float(np.mean([r[2] for r in self.regret.values()])) if self.regret else 0.0


@dataclass
class NodeRun:
    """One episode of a bandit run through the nodes, as observed on ROS."""
    expected_regret: np.ndarray     # (T,) per pull, from the env's regret topic
    cumulative_regret: np.ndarray   # (T,)
    optimal: np.ndarray             # (T,) bool
    actions: np.ndarray             # (T,) the agent's actions (-1 where none was seen)
    counts: np.ndarray              # (K,) pulls per arm after the episode
    q: np.ndarray                   # (K,) the agent's estimates after the episode
    missing_regret: int
    missing_actions: int


class BanditNodes:
    """Starts the two nodes (after the recorder, with a ``recording``; the episodes begin once
    the monitor hears the env's regret and everything is matched, so it and the bag see the
    first pull), follows one episode, and stops them (the recorder last). Use as a context
    manager."""

    def __init__(self, monitor: BanditMonitor, log_dir: str, namespace: str = '/',
                 params_file: str | None = None, env_parameters: dict | None = None,
                 agent_parameters: dict | None = None, recording=None):
        self.monitor = monitor
        self.recording = recording      # an rl_bag.launch.Recording, started first
        self.log_dir = log_dir
        self.namespace = namespace
        self.params_file = params_file
        self.env_parameters = env_parameters or {}
        self.agent_parameters = agent_parameters or {}
        self.launch = Launch(log_dir)

    def __enter__(self):
        self.launch.__enter__()
        return self

    def __exit__(self, *exc):
        return self.launch.__exit__(*exc)

    def stop(self) -> dict[str, int]:
        return self.launch.stop_all()

    def check_alive(self) -> None:
        self.launch.check_alive()

    def _spin_until(self, predicate, timeout: float, what: str) -> None:
        def done():
            self.check_alive()
            return predicate()
        if not self.monitor.spin_until(done, timeout):
            raise TimeoutError(f'no {what} within {timeout:.0f} s (logs in {self.log_dir}/)')

    def start(self, timeout: float = 30.0) -> None:
        m, recording = self.monitor, self.recording
        recorder_ready = recording.matched if recording is not None else None
        start_run(self.launch, m, self.namespace, params_file=self.params_file,
                  env_parameters=self.env_parameters, agent_parameters=self.agent_parameters,
                  recorder_command=recording.command() if recording is not None else None,
                  recorder_ready=recorder_ready, timeout=timeout, start=False)
        self._spin_until(lambda: m.description is not None
                         and m.regret_sub.get_publisher_count() > 0, timeout, 'env node')
        if m.description.get('env_id') != 'Bandit-v0':
            raise RuntimeError(f'the env node serves {m.description.get("env_id")}, '
                               f'not a bandit')
        wait_matched(self.launch, m, recorder_ready, timeout=timeout)
        m.reset_env()

    def horizon(self) -> int:
        return int(self.monitor.description['parameters']['horizon'])

    def wait_episode(self, timeout: float, on_progress=None, period: float = 0.5) -> NodeRun:
        """Spins until the episode is over and the agent's snapshot after it is in."""
        m, horizon = self.monitor, self.horizon()
        finished = lambda: ((m.pulls() >= horizon or m.episode_finished())  # noqa: E731
                            and m.counts is not None and int(m.counts.sum()) >= horizon)
        if on_progress is None:
            self._spin_until(finished, timeout, f'end of the {horizon}-pull episode')
        else:
            deadline = time.monotonic() + timeout
            while not finished():
                if time.monotonic() > deadline:
                    raise TimeoutError(f'no end of the {horizon}-pull episode within '
                                       f'{timeout:.0f} s (logs in {self.log_dir}/)')
                m.spin_until(lambda: False, period)
                self.check_alive()
                on_progress(m)
        # The agent's statistics may overtake the last regret rows: let those drain.
        last, quiet_since = m.pulls(), time.monotonic()
        while m.pulls() < horizon and time.monotonic() - quiet_since < 2.0:
            m.spin_until(lambda: False, 0.1)
            if m.pulls() != last:
                last, quiet_since = m.pulls(), time.monotonic()
        steps = np.arange(1, horizon + 1)
        rows = [m.regret.get(int(k)) for k in steps]
        regret = np.array([r[0] if r else np.nan for r in rows])
        cumulative = np.array([r[1] if r else np.nan for r in rows])
        optimal = np.array([bool(r and r[2]) for r in rows])
        actions = np.array([m.actions.get(int(k), -1) for k in range(horizon)])
        # The Q-table goes out just before the counts, on its own topic: let it arrive. After
        # its one training episode the agent only exploits, so neither changes any more.
        m.spin_until(lambda: False, 0.3)
        q = m.q_table[0].copy() if m.q_table is not None else np.full(len(m.counts), np.nan)
        return NodeRun(regret, cumulative, optimal, actions, m.counts.copy(), q,
                       sum(r is None for r in rows), int(np.sum(actions < 0)))


def bandit_parameters(env_config, env_seed: int, algorithm: str, parameters: dict,
                      agent_seed: int) -> tuple[dict, dict]:
    """The two nodes' ROS parameters for one run (one training episode, then greedy)."""
    env = dict(env_id='Bandit-v0', seed=int(env_seed), **{
        k: v for k, v in env_config.as_dict().items() if not (k == 'probs' and not v)})
    agent = dict(algorithm=algorithm, seed=int(agent_seed), train_episodes=1, q_table_every=1,
                 snapshot_period=0.5, **parameters)
    return env, agent
