"""Test harness: domain leases, node processes and a monitor node, all cleaned up."""
from __future__ import annotations

import fcntl
import os
import tempfile

import numpy as np
import rclpy

from rl_agent_node.q_learning import QLearningConfig
from rl_env_node.envs.frozen_lake import FrozenLakeConfig
from rl_experiments.in_process import run_in_process
from rl_runtime.monitor import RunMonitor
from rl_runtime.isolation import PROFILE_VARIABLES, isolated_environment
from rl_runtime.launching import Launch, NodeProcess
from rl_tools import daemon

# Fast DDS accepts domain ids 0..232; 0 is everybody's default, so leases start at 1.
DOMAIN_IDS = range(1, 233)
LOCK_DIR = os.path.join(tempfile.gettempdir(), 'rl_ros2_domains')


def keep_on_this_machine(patch, domain_id: int) -> dict:
    """Sets ``domain_id`` and what a user gets from scripts/ros_env.sh without a range (the
    loopback profile) in this process's environment with ``patch`` (a pytest MonkeyPatch);
    returns the environment for child processes."""
    patch.setenv('ROS_DOMAIN_ID', str(domain_id))
    for variable in ('ROS_STATIC_PEERS', 'ROS_AUTOMATIC_DISCOVERY_RANGE', *PROFILE_VARIABLES):
        patch.delenv(variable, raising=False)
    for variable, value in isolated_environment().items():
        if os.environ.get(variable) != value:
            patch.setenv(variable, value)
    return dict(os.environ)


class DomainLease:
    """Holds an exclusive file lock on one domain id for as long as the context lasts, so
    concurrent test runs on this machine never share a DDS domain."""

    def __enter__(self) -> int:
        os.makedirs(LOCK_DIR, exist_ok=True)
        start = os.getpid() % len(DOMAIN_IDS)
        for offset in range(len(DOMAIN_IDS)):
            domain_id = DOMAIN_IDS[(start + offset) % len(DOMAIN_IDS)]
            handle = open(os.path.join(LOCK_DIR, f'{domain_id}.lock'), 'w')
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                handle.close()
                continue
            self.handle, self.domain_id = handle, domain_id
            return domain_id
        raise RuntimeError('every ROS domain id is leased by another test run')

    def __exit__(self, *exc):
        daemon.stop(self.domain_id)   # a tool may have started the domain's graph daemon
        fcntl.flock(self.handle, fcntl.LOCK_UN)
        self.handle.close()
        return False


class RunHarness:
    """The test's launch (rl_runtime.launching.Launch: logs, alive checks, clean stop) and
    its monitor nodes."""

    def __init__(self, env: dict, log_dir):
        self.env = env
        self.log_dir = str(log_dir)
        self.launch = Launch(self.log_dir, env)
        self.monitors: list[RunMonitor] = []
        self.context_started = False

    @property
    def processes(self) -> list[NodeProcess]:
        return self.launch.processes

    def start_node(self, package: str, executable: str, name: str | None = None,
                   **command_kwargs) -> NodeProcess:
        return self.launch.node(package, executable,
                                name or f'{executable}_{len(self.processes)}', **command_kwargs)

    def start_env(self, **kwargs) -> NodeProcess:
        return self.start_node('rl_env_node', 'env_node', **kwargs)

    def start_agent(self, **kwargs) -> NodeProcess:
        return self.start_node('rl_agent_node', 'agent_node', **kwargs)

    def log(self, proc: NodeProcess) -> str:
        return proc.log()

    def monitor(self, namespace: str = '/') -> RunMonitor:
        if not self.context_started:
            rclpy.init()
            self.context_started = True
        monitor = RunMonitor(namespace=namespace, name=f'test_monitor_{len(self.monitors)}')
        self.monitors.append(monitor)
        return monitor

    def close(self) -> None:
        self.launch.stop_all()
        for monitor in self.monitors:
            monitor.destroy_node()
        if self.context_started:
            rclpy.try_shutdown()


# The agent parameters the node tests train with, beside the defaults.
TRAINING_PARAMS = {'epsilon_decay': 0.998}


def in_process_run(seed: int, episodes: int, num_envs: int = 1, lanes: int = 0):
    """The same seeded run without ROS (rl_experiments.in_process runs the nodes' own env and
    agent servers), on the default slippery 4x4 map, for ``episodes`` training episodes (where
    an agent with ``train_episodes`` switches to evaluation)."""
    return run_in_process(FrozenLakeConfig(), seed, 'q_learning',
                          QLearningConfig(**TRAINING_PARAMS), seed, episodes,
                          num_envs=num_envs, lanes=lanes)


def in_process_q_table(seed: int, episodes: int, num_envs: int = 1,
                       lanes: int = 0) -> np.ndarray:
    """The Q-table of :func:`in_process_run`."""
    return in_process_run(seed, episodes, num_envs, lanes).algo.table()
