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

from rl_msgs_py import contract
from rl_runtime.launching import Launch, NodeExited as NodeFailed  # noqa: F401 (API)
from rl_runtime.monitor import ActionCounts, ActionRows, RegretRows, RunMonitor
from rl_runtime.run_launch import RunDescription, start_run


def bandit_monitor(namespace: str = '/', name: str = 'bandit_monitor', episode: int = 0,
                   record_actions: bool = False) -> RunMonitor:
    """The run monitor with what a bandit run shows: per-step regret (env), action counts and,
    with ``record_actions``, actions (agent), for episode ``episode`` of env 0."""
    handlers = (RegretRows(1, episode), ActionCounts()) + \
        ((ActionRows(episode),) if record_actions else ())
    return RunMonitor(namespace=namespace, name=name, handlers=handlers)


def optimal_share(regret: RegretRows) -> float:
    """The share of env 0's pulls seen that were optimal."""
    return float(np.mean([r[2] for r in regret.steps.values()])) if regret.steps else 0.0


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

    def __init__(self, monitor: RunMonitor, log_dir: str, namespace: str = '/',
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
        def ready(m: RunMonitor) -> bool:
            if m.description is None or not m.matched_writers(contract.TOPIC_REGRET):
                return False
            if m.description.get('env_id') != 'Bandit-v0':
                raise RuntimeError(f'the env node serves {m.description.get("env_id")}, '
                                   f'not a bandit')
            return True
        start_run(self.launch, self.monitor, RunDescription(
            self.namespace, self.env_parameters, self.agent_parameters,
            params_file=self.params_file, recording=self.recording, ready=ready),
            timeout=timeout)

    def horizon(self) -> int:
        return int(self.monitor.description['parameters']['horizon'])

    def wait_episode(self, timeout: float, on_progress=None, period: float = 0.5) -> NodeRun:
        """Spins until the episode is over and the agent's snapshot after it is in."""
        m, horizon = self.monitor, self.horizon()
        regret, counts = m.handler(RegretRows), m.handler(ActionCounts)

        def finished() -> bool:
            # The agent's statistics of the episode are in (it has learned from every pull).
            episode_done = any(e['env_index'] == 0 and e['episode_id'] == regret.episode
                               and not e['evaluation'] for e in m.episodes)
            return ((regret.pulls[0] >= horizon or episode_done) and counts.counts is not None
                    and int(counts.counts[0].sum()) >= horizon)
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
        last, quiet_since = int(regret.pulls[0]), time.monotonic()
        while regret.pulls[0] < horizon and time.monotonic() - quiet_since < 2.0:
            m.spin_until(lambda: False, 0.1)
            if regret.pulls[0] != last:
                last, quiet_since = int(regret.pulls[0]), time.monotonic()
        steps = np.arange(1, horizon + 1)
        rows = [regret.steps.get(int(k)) for k in steps]
        expected = np.array([r[0] if r else np.nan for r in rows])
        cumulative = np.array([r[1] if r else np.nan for r in rows])
        optimal = np.array([bool(r and r[2]) for r in rows])
        seen = m.handler(ActionRows)
        actions = np.array([seen.actions.get(int(k), -1) if seen else -1
                            for k in range(horizon)])
        # The Q-table goes out just before the counts, on its own topic: let it arrive. After
        # its one training episode the agent only exploits, so neither changes any more.
        m.spin_until(lambda: False, 0.3)
        pulls = counts.counts[0]
        q = m.q_table[0].copy() if m.q_table is not None else np.full(len(pulls), np.nan)
        return NodeRun(expected, cumulative, optimal, actions, pulls.copy(), q,
                       sum(r is None for r in rows), int(np.sum(actions < 0)))


def bandit_parameters(env_config, env_seed: int, algorithm: str, parameters: dict,
                      agent_seed: int) -> tuple[dict, dict]:
    """The two nodes' ROS parameters for one run (one training episode, then greedy)."""
    env = dict(env_id='Bandit-v0', seed=int(env_seed), **{
        k: v for k, v in env_config.as_dict().items() if not (k == 'probs' and not v)})
    agent = dict(algorithm=algorithm, seed=int(agent_seed), train_episodes=1, q_table_every=1,
                 snapshot_period=0.5, **parameters)
    return env, agent
