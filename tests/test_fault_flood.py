"""Floods of garbage while training. Every message is refused whole before any per-row work (the
env by its serialized size, the agent by its writer), the refusals are counted and logged once
per diagnostics period, diagnostics keep coming, and the training is exactly the undisturbed
one's. The training's wall time is printed, not asserted (the rogues, the nodes and the test
share two cores with other work).

* Every kind at a set rate: FLOOD_RATE messages a second from each of two rogue processes, one
  cycling through every kind of action message the env must refuse one by one (malformed,
  another run's, stale steps), the other flooding the agent's `state` and `reward` with its
  own kinds. None is longer than a valid message, so nobody is ignored: each is refused.
* Maximal messages at the full rate of a publisher: 50,000-row messages (1.6 MB),
  as fast as one rclpy publisher sends them, on `action`, then on `state` and `reward`. After
  IGNORE_OVERSIZED_AFTER of them the refusing node has DDS ignore the rogue's participant.

At the full rate of a publisher of *small* messages (``tests/rogue.py NS flood-actions`` without
``--rate``, tens of thousands a second) the run stays correct but stops: such a flood outruns
what the env can take and refuse, and the real action is lost among it (docs/security.md)."""
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from fault_suite import (AGENT_STATUS, CONVERGED, ENV_STATUS, exact_value, report,
                         rogue_figure, start_rogue, stop_rogue, stop_run, train,
                         undisturbed_q_table, wait_log)

from rl_msgs_py import contract
from rl_runtime.writer_ids import IGNORE_OVERSIZED_AFTER

SEED = 2
# Messages a second from each rogue: twice the lock-step's own message rate at one env.
FLOOD_RATE = 2000
# An oversized action message: 50,000 rows, 1.6 MB.
MAXIMAL_ROWS = 50_000
# The longest silence of a node's diagnostics (published every second) that passes: far above
# any scheduling hiccup, far below the stall that parsing oversized messages one by one causes.
DIAGNOSTICS_GAP = 10.0


def diagnostics_times(monitor) -> dict[str, list[float]]:
    """Arrival times of each node's diagnostics on the monitor's namespace, as they come."""
    times = {ENV_STATUS: [], AGENT_STATUS: []}

    def on_diagnostics(msg):
        for status in msg.status:
            for suffix, arrivals in times.items():
                if status.name.endswith(suffix):
                    arrivals.append(time.monotonic())
    monitor.create_subscription(DiagnosticArray, contract.TOPIC_DIAGNOSTICS, on_diagnostics,
                                contract.MONITOR_QOS)
    return times


def longest_gap(arrivals: list[float], start: float, end: float) -> float:
    marks = [start] + [t for t in arrivals if start <= t <= end] + [end]
    return max(b - a for a, b in zip(marks, marks[1:]))


def flooded_run(run_harness, namespace: str, rogues: dict[str, list[str]], nice: int = 0):
    """Trains SEED in ``namespace`` with a rogue process per ``rogues`` entry (name: rogue.py
    arguments after the namespace) flooding from the first episode to the last. Returns
    (monitor, training seconds, figures), having checked that the training is the undisturbed
    one's and that diagnostics kept coming."""
    started, flood = [], {}

    def start_rogues(monitor):
        flood['times'] = diagnostics_times(monitor)
        for name, args in rogues.items():
            started.append(start_rogue(run_harness, namespace, *args, name=name, nice=nice))
        for proc in started:
            assert wait_log(proc, 'flooding', monitor), proc.log()
        flood['start'] = time.monotonic()

    monitor, seconds = train(run_harness, namespace, SEED, start_rogues)
    end = time.monotonic()
    sent = {name: rogue_figure(stop_rogue(proc), 'sent')
            for name, proc in zip(rogues, started)}
    stop_run(run_harness, namespace)
    gaps = {name: longest_gap(arrivals, flood['start'], end)
            for name, arrivals in flood['times'].items()}
    figures = {f'{name}_sent': count for name, count in sent.items()}
    figures.update(rogue_rate_per_s=sum(sent.values()) / (end - flood['start']),
                   longest_env_diagnostics_gap_s=gaps[ENV_STATUS],
                   longest_agent_diagnostics_gap_s=gaps[AGENT_STATUS],
                   exact_greedy=exact_value(monitor.q_table),
                   # what the middleware dropped unseen (a flood outruns a reader's history)
                   env_lost=monitor.counter(ENV_STATUS, 'lost'),
                   agent_lost=monitor.counter(AGENT_STATUS, 'lost'),
                   agent_lost_foreign=monitor.counter(AGENT_STATUS, 'lost_foreign'),
                   env_ignored=monitor.counter(ENV_STATUS, 'ignored_participants'),
                   agent_ignored=monitor.counter(AGENT_STATUS, 'ignored_participants'))
    assert all(count > 100 for count in sent.values()), sent
    assert all(gap < DIAGNOSTICS_GAP for gap in gaps.values()), gaps
    # Not disturbed at all: the Q-table of the same seeded run without any rogue.
    assert np.array_equal(monitor.q_table, undisturbed_q_table(SEED))
    assert figures['exact_greedy'] >= CONVERGED
    return monitor, seconds, figures


def test_floods_of_every_kind_leave_the_run_serving_and_training_unchanged(run_harness):
    monitor, seconds, figures = flooded_run(run_harness, '/flood', {
        'rogue_actions': ['flood-actions', '--rate', str(FLOOD_RATE),
                          '--kinds', 'malformed,foreign,stale'],
        'rogue_inputs': ['flood-inputs', '--rate', str(FLOOD_RATE),
                         '--kinds', 'malformed,foreign']})
    env = {k: monitor.counter(ENV_STATUS, f'rejected_{k}') for k in ('malformed', 'foreign',
                                                                      'stale')}
    agent_foreign = monitor.counter(AGENT_STATUS, 'rejected_foreign')
    report('flood', **figures, env_rejected_malformed=env['malformed'],
           env_rejected_foreign=env['foreign'], env_rejected_stale=env['stale'],
           agent_rejected_foreign=agent_foreign, training_seconds=seconds)
    assert all(v > 100 for v in env.values()), env
    assert agent_foreign > 1000
    assert figures['env_ignored'] == figures['agent_ignored'] == 0


def test_full_rate_floods_of_maximal_messages_leave_training_unchanged(run_harness):
    maximal = ['--kinds', 'oversized', '--oversized-rows', str(MAXIMAL_ROWS)]
    # (rogue, its flood, the status and counter of the node that refuses it)
    for rogue, behaviour, status, counter in [
            ('actions', 'flood-actions', ENV_STATUS, 'env_rejected_malformed'),
            ('inputs', 'flood-inputs', AGENT_STATUS, 'agent_rejected_foreign')]:
        monitor, seconds, figures = flooded_run(run_harness, f'/flood_{rogue}', {
            f'rogue_{rogue}': [behaviour, *maximal]}, nice=19)
        refused = monitor.counter(status, counter.split('_', 1)[1])
        report(f'flood_maximal_{rogue}', **figures, **{counter: refused},
               training_seconds=seconds)
        # Refused until the refusing node had DDS ignore the rogue (what was already queued
        # is still refused); the other node never saw a message long enough to ignore anyone.
        # On a loaded machine the middleware may drop most of a nice'd rogue's 1.6 MB samples
        # before the short run ends: then the rogue is not ignored yet, but all that came was
        # refused.
        assert refused >= 1, figures
        ignoring = int(refused >= IGNORE_OVERSIZED_AFTER)
        ignored = {'actions': (ignoring, 0), 'inputs': (0, ignoring)}[rogue]
        assert (figures['env_ignored'], figures['agent_ignored']) == ignored, (refused, figures)
