"""Runs inside one test host: watches a run over ROS and writes what it saw as JSON.

    python two_host_probe.py NAMESPACE EPISODES OUT.json [TIMEOUT]

Waits for the agent's latched Q-table and EPISODES evaluation episodes, then writes
{"q_table": [[...]], "returns": [...], "lengths": [...], "env_status": {...}} (the env's
action-input diagnostics, the first sent after all that arrived); exit 1 on timeout.
"""
import json
import sys

import rclpy

from rl_runtime.monitor import RunMonitor

ENV_STATUS = 'env_node: action input'


def main() -> int:
    namespace, episodes, out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    timeout = float(sys.argv[4]) if len(sys.argv) > 4 else 600.0
    rclpy.init()
    monitor = RunMonitor(namespace=namespace, name='two_host_probe')
    try:
        ok = monitor.spin_until(lambda: monitor.q_table is not None
                                and len(monitor.evaluation_episodes()) >= episodes, timeout)
        before = monitor.status(ENV_STATUS)
        ok = ok and monitor.spin_until(lambda: monitor.status(ENV_STATUS)
                                       and monitor.status(ENV_STATUS) is not before, 10)
        evals = sorted(monitor.evaluation_episodes(), key=lambda e: e['episode_id'])[:episodes]
        with open(out, 'w') as f:
            json.dump({'q_table': None if monitor.q_table is None else monitor.q_table.tolist(),
                       'returns': [e['return'] for e in evals],
                       'lengths': [e['length'] for e in evals],
                       'env_status': monitor.status(ENV_STATUS)}, f)
        return 0 if ok else 1
    finally:
        monitor.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    raise SystemExit(main())
