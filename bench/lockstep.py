"""``make bench``: the FrozenLake lock-step loop through ROS, beside its floors, in one run.

1. in-process Gymnasium loop (env.step with the agent's own work, no ROS);
2. raw rclpy ping-pong between two processes with the contract's message sizes: one message
   each way, and the lock-step's pattern (a reward- and a state-sized message there, one back);
   also with rclpy's EventsExecutor, to show why the nodes use the SingleThreadedExecutor;
3. the real thing: env_node and agent_node processes stepping in lock-step (Q-learning
   training on slippery 4x4), measured from the env's own step counter.
The protocol's cost is 3 against 2. Figures are printed, never asserted.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np
import rclpy
from rclpy.signals import SignalHandlerOptions

from rl_agent_node.in_process import train
from rl_agent_node.q_learning import QLearning, QLearningConfig
from rl_runtime.monitor import RunMonitor
from rl_runtime.processes import ProcessGroup, node_command
from rl_env_node.envs.frozen_lake import FrozenLakeConfig, make_frozen_lake

HERE = os.path.dirname(os.path.abspath(__file__))


def in_process_rate(seconds: float) -> float:
    env = make_frozen_lake(FrozenLakeConfig())
    algo = QLearning(QLearningConfig(epsilon_decay=0.998), 16, 4, np.random.default_rng(0))
    steps, start, seed = 0, time.perf_counter(), 0
    while time.perf_counter() - start < seconds:
        steps += sum(length for _, length in train(env, algo, 50, seed))
        seed += 1
    return steps / (time.perf_counter() - start)


def ping_pong_rate(seconds: float, executor: str, pattern: str = 'single') -> float:
    """Round trips/s, or NaN when the executor does not complete the exchange."""
    opts = ['--executor', executor, '--pattern', pattern]
    with ProcessGroup() as group:
        group.start('echo', [sys.executable, os.path.join(HERE, 'pingpong.py'), 'echo', *opts])
        try:
            out = subprocess.run([sys.executable, os.path.join(HERE, 'pingpong.py'), 'ping',
                                  '--seconds', str(seconds), *opts],
                                 capture_output=True, text=True, timeout=seconds + 20)
        except subprocess.TimeoutExpired:
            return float('nan')
    result = json.loads(out.stdout.strip().splitlines()[-1]) if out.stdout.strip() else {}
    return result.get('round_trips_per_s', float('nan'))


def lockstep_rate(seconds: float) -> float:
    with ProcessGroup() as group:
        for package, exe, params in (('rl_env_node', 'env_node', {'diagnostics_period': 0.5}),
                                     ('rl_agent_node', 'agent_node', {})):
            group.start(exe, node_command(package, exe, namespace='/bench', parameters=params),
                        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        monitor = RunMonitor(namespace='/bench', name='bench_monitor')
        try:
            def steps():
                return monitor.counter('env_node: action input', 'steps')
            if not monitor.spin_until(lambda: steps() > 2000, 60):  # warm up past discovery
                raise RuntimeError(f'the nodes did not step (exit codes '
                                   f'{[p.poll() for p in group.processes]})')
            s0, t0 = steps(), time.perf_counter()
            monitor.spin_until(lambda: time.perf_counter() - t0 >= seconds, seconds + 5)
            monitor.spin_until(lambda: steps() > s0 and False, 0.6)  # one more diagnostics
            return (steps() - s0) / (time.perf_counter() - t0)
        finally:
            monitor.destroy_node()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--seconds', type=float, default=10.0, help='length of each measurement')
    p.add_argument('--repeats', type=int, default=3, help='alternating rounds; best is kept')
    args = p.parse_args(argv)
    os.environ.setdefault('ROS_DOMAIN_ID', str(200 + os.getpid() % 30))
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    try:
        rates = {'in_process': [], 'ping_pong': [], 'ping_pong_2to1': [],
                 'ping_pong_events': [], 'lockstep': []}
        for _ in range(args.repeats):   # alternate, so background load hits all alike
            rates['in_process'].append(in_process_rate(args.seconds / 2))
            rates['ping_pong'].append(ping_pong_rate(args.seconds, 'single'))
            rates['ping_pong_2to1'].append(ping_pong_rate(args.seconds, 'single', 'lockstep'))
            if not rates['ping_pong_events']:   # once: it spins a core while it waits
                rates['ping_pong_events'].append(ping_pong_rate(args.seconds, 'events'))
            rates['lockstep'].append(lockstep_rate(args.seconds))
        best = {k: max(v) if not all(np.isnan(v)) else float('nan') for k, v in rates.items()}
        print(f'in-process Gymnasium + Q-learning loop   {best["in_process"]:9.0f} steps/s')
        print(f'raw rclpy ping-pong (SingleThreaded)     {best["ping_pong"]:9.0f} round trips/s')
        print(f'raw rclpy ping-pong, 2 messages there   {best["ping_pong_2to1"]:9.0f} '
              f'round trips/s  (the lock-step message pattern)')
        events = best['ping_pong_events']
        print('raw rclpy ping-pong (EventsExecutor)     ' + (
            f'{events:9.0f} round trips/s' if events == events
            else '   did not complete the exchange'))
        print(f'lock-step env_node <-> agent_node        {best["lockstep"]:9.0f} steps/s')
        for label, key in (('1+1 messages', 'ping_pong'), ('2+1 messages', 'ping_pong_2to1')):
            cost = 1 - best['lockstep'] / best[key]
            print(f'protocol cost vs raw ping-pong ({label}) {100 * cost:6.1f} %  '
                  f'(target <= 10 %)')
        print('all rounds: ' + json.dumps(
            {k: [round(x) if x == x else None for x in v] for k, v in rates.items()}))
        return 0
    finally:
        rclpy.try_shutdown()


if __name__ == '__main__':
    raise SystemExit(main())
