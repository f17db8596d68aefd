"""Floods of garbage while training, FLOOD_RATE messages a second from each of two rogue processes
cycling through every kind of action message the env must refuse (50,000-row ones of 1.6 MB,
malformed, another run's, stale steps), and another flooding the agent's `state` and `reward`
with its own kinds. Every message is refused whole before any per-row work (the env by its
serialized size, the agent by its writer), the refusals are counted and logged once per
diagnostics period, diagnostics keep coming, and the training is exactly the undisturbed one's.
The throughput beside an undisturbed run is printed (not asserted: the two rogues, the nodes
and the test share two cores with other work).

At the full rate of a publisher (``tests/rogue.py NS flood-actions`` without ``--rate``) the
run keeps serving and stays undisturbed but slows to a crawl: every real action waits behind up
to a queue's depth of garbage that must be taken to be refused (docs/security.md)."""
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from fault_suite import (AGENT_STATUS, CONVERGED, ENV_STATUS, EPISODES, exact_value, report,
                         rogue_figure, start_rogue, stop_rogue, train, wait_log)
from ros_harness import in_process_q_table

from rl_msgs_py import contract

SEED = 2
# Messages a second from each rogue: twice the lock-step's own message rate at one env.
FLOOD_RATE = 2000
# The longest silence of a node's diagnostics (published every second) that passes: what the
# issue saw was 25-45 s per oversized message; this is far above any scheduling hiccup.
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


def test_floods_of_garbage_leave_the_run_serving_and_training_unchanged(run_harness):
    _, calm_seconds = train(run_harness, '/calm', SEED)
    rogues, flood = [], {}

    def start_rogues(monitor):
        flood['times'] = diagnostics_times(monitor)
        rogues.append(start_rogue(run_harness, '/flood', 'flood-actions', '--rate',
                                  str(FLOOD_RATE), name='rogue_actions'))
        rogues.append(start_rogue(run_harness, '/flood', 'flood-inputs', '--rate',
                                  str(FLOOD_RATE), name='rogue_inputs'))
        for proc in rogues:
            assert wait_log(proc, 'flooding', monitor), proc.log()
        flood['start'] = time.monotonic()

    monitor, flood_seconds = train(run_harness, '/flood', SEED, start_rogues)
    end = time.monotonic()
    logs = [stop_rogue(proc) for proc in rogues]
    sent = [rogue_figure(log, 'sent') for log in logs]
    env = {k: monitor.counter(ENV_STATUS, f'rejected_{k}') for k in ('malformed', 'foreign',
                                                                      'stale')}
    agent_foreign = monitor.counter(AGENT_STATUS, 'rejected_foreign')
    gaps = {name: longest_gap(arrivals, flood['start'], end)
            for name, arrivals in flood['times'].items()}
    exact = exact_value(monitor.q_table)
    report('flood', action_messages_sent=sent[0], input_messages_sent=sent[1],
           rogue_rate_per_s=sum(sent) / (end - flood['start']),
           env_rejected_malformed=env['malformed'], env_rejected_foreign=env['foreign'],
           env_rejected_stale=env['stale'], agent_rejected_foreign=agent_foreign,
           longest_env_diagnostics_gap_s=gaps[ENV_STATUS],
           longest_agent_diagnostics_gap_s=gaps[AGENT_STATUS],
           throughput_vs_undisturbed=calm_seconds / flood_seconds, exact_greedy=exact)
    assert all(s > 1000 for s in sent), logs
    assert all(v > 100 for v in env.values()), env
    assert agent_foreign > 1000
    assert all(gap < DIAGNOSTICS_GAP for gap in gaps.values()), gaps
    # Not disturbed at all: the Q-table of the same seeded run without any rogue.
    assert np.array_equal(monitor.q_table, in_process_q_table(SEED, EPISODES))
    assert exact >= CONVERGED
