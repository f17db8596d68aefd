"""What the fault tests share: the run they train, the rogue process, and their one-line report.

Every fault test prints one line ``FAULT <name>: figure=value, ...`` (run them with ``-s``:
``scripts/ros_env.sh python -m pytest -s tests/test_fault_*.py``); docs/security.md quotes
the figures.
"""
from __future__ import annotations

import os
import signal
import sys
import time

import numpy as np

from rl_agent_node.finite_horizon import policy_return
from rl_env_node.envs.frozen_lake import FrozenLakeConfig, make_frozen_lake, tabular_model
from ros_harness import TRAINING_PARAMS, in_process_q_table

from rl_runtime.run_launch import RunDescription, start_run, wait_matched

MODEL = tabular_model(make_frozen_lake(FrozenLakeConfig()))
# Training episodes after which the greedy policy of a seeded run is near-optimal (as in
# tests/test_rogue_publisher.py), and the bar for it: the exact value within 100 steps.
EPISODES = 1500
CONVERGED = 0.70
# Envs in every batch: each message carries rows of 16 envs, and the same training takes a
# sixteenth of the round trips (the seeds the tests use reach CONVERGED at this size).
NUM_ENVS = 16
ROGUE = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'rogue.py')
ENV_STATUS, AGENT_STATUS = 'env_node: action input', 'agent_node: env input'


def report(name: str, **figures) -> None:
    """The fault suite's line for one test."""
    text = ', '.join(f'{k}={v:.3g}' if isinstance(v, float) else f'{k}={v}'
                     for k, v in figures.items())
    print(f'\nFAULT {name}: {text}', flush=True)


def exact_value(q_table) -> float:
    """The exact success probability of the greedy policy within 100 steps."""
    return float(policy_return(MODEL, np.asarray(q_table).argmax(axis=1), 100))


def undisturbed_q_table(seed: int) -> np.ndarray:
    """The Q-table of :func:`train`'s run without any rogue: the same seeds in one process."""
    return in_process_q_table(seed, EPISODES, num_envs=NUM_ENVS)


def agent_parameters(seed: int, episodes: int = EPISODES, **extra) -> dict:
    return {'seed': seed, 'train_episodes': episodes, 'q_table_every': 0,
            **TRAINING_PARAMS, **extra}


def start_rogue(harness, namespace: str, behaviour: str, *args: str, name: str = 'rogue',
                nice: int = 0):
    """tests/rogue.py as a member of the test's launch (stopped with it), at ``nice``."""
    return harness.launch.start(name, ['nice', '-n', str(nice), sys.executable, ROGUE,
                                       namespace, behaviour, *args])


def stop_rogue(proc) -> str:
    """SIGTERM; returns the rogue's log (its last line: what it sent)."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(30)
    return proc.log()


def rogue_figure(log: str, key: str) -> int:
    """``sent`` or ``answered`` from the rogue's last line."""
    words = log.rsplit('rogue: sent', 1)[-1].split()
    figures = {'sent': words[0], 'answered': words[2]} if len(words) >= 3 else {}
    return int(figures.get(key, 0))


def wait_log(proc, text: str, monitor, timeout: float = 60) -> bool:
    return monitor.spin_until(lambda: text in proc.log() or proc.poll() is not None, timeout) \
        and text in proc.log()


def rogue_hook(harness, namespace: str, behaviour: str, ready: str):
    """(a ``train`` hook that starts a rogue and waits for its ``ready`` line, the list the
    started rogue lands in)."""
    started = []

    def start(monitor):
        started.append(start_rogue(harness, namespace, behaviour))
        assert wait_log(started[0], ready, monitor), started[0].log()
    return start, started


def stop_run(harness, namespace: str) -> None:
    """Stops the nodes started in ``namespace`` (after training they go on evaluating, and
    would share the cores with whatever the test runs next)."""
    for proc in harness.launch.processes:
        if f'__ns:={namespace}' in proc.cmd and proc.poll() is None:
            proc.stop()


def train(run_harness, namespace, seed, before_start=None, before_nodes=None,
          env_parameters=None, episodes: int = EPISODES):
    """Env and agent in ``namespace``, training ``episodes``; ``before_nodes(monitor)`` runs
    before they are started, ``before_start(monitor)`` once both are up and before the episodes
    start. Returns the monitor once training has ended and the seconds from the first reset to
    the last training episode."""
    monitor = run_harness.monitor(namespace)
    launch = run_harness.launch
    if before_nodes is not None:
        before_nodes(monitor)
    start_run(launch, monitor, RunDescription(
        namespace, {'seed': seed, 'num_envs': NUM_ENVS, **(env_parameters or {})},
        agent_parameters(seed, episodes)), start=False)
    if before_start is not None:
        before_start(monitor)
    wait_matched(launch, monitor)
    monitor.reset_env()
    start = time.monotonic()
    assert monitor.spin_until(lambda: len(monitor.training_episodes()) >= episodes
                              and monitor.q_tables_received >= 1, 600), \
        f'{len(monitor.training_episodes())} training episodes'
    seconds = time.monotonic() - start
    monitor.spin_until(lambda: False, 1.5)      # the last diagnostics
    return monitor, seconds
