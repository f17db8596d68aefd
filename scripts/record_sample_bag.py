"""Records bags/sample: a short real run (150 training episodes, then 50 greedy ones).

    scripts/ros_env.sh python scripts/record_sample_bag.py [--output bags/sample]

The same nodes and recorder as `make demo`, just fewer episodes, so the bag stays small
enough to keep in git and the analysis can be tried without training first.
"""
from __future__ import annotations

import argparse
import os
import shutil
import sys

import rclpy
from rclpy.signals import SignalHandlerOptions

from rl_bag.launch import ENV_TOPICS, Recording
from rl_runtime.monitor import RunMonitor
from rl_runtime.launching import ProcessGroup, node_command

NAMESPACE = '/sample'


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--output', default=os.path.join('bags', 'sample'))
    parser.add_argument('--train-episodes', type=int, default=150)
    parser.add_argument('--eval-episodes', type=int, default=50)
    args = parser.parse_args()
    if os.path.exists(args.output):
        shutil.rmtree(args.output)
    log_dir = os.path.join('log', 'sample')
    os.makedirs(log_dir, exist_ok=True)
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    recording = Recording(os.path.dirname(args.output), name=os.path.basename(args.output),
                          namespace=NAMESPACE, ready_dir=log_dir)
    with ProcessGroup() as group:
        def start(name, cmd):
            log = open(os.path.join(log_dir, f'{name}.log'), 'w')
            return group.start(name, cmd, stdout=log, stderr=log)

        recorder = start('recorder', recording.command())
        if not recording.wait_ready(60.0, failed=lambda: recorder.poll() is not None):
            print('recorder did not start', file=sys.stderr)
            return 1
        env = start('env_node', node_command('rl_env_node', 'env_node', namespace=NAMESPACE,
                                             parameters={'seed': 0}))
        if not recording.wait_matched(ENV_TOPICS, 60.0, failed=lambda: env.poll() is not None):
            print('the recorder did not match the env', file=sys.stderr)
            return 1
        start('agent_node', node_command('rl_agent_node', 'agent_node', namespace=NAMESPACE,
                                         parameters={'seed': 0, 'epsilon_decay': 0.97,
                                                     'learning_rate': 0.2,
                                                     'train_episodes': args.train_episodes,
                                                     'q_table_every': 25}))
        monitor = RunMonitor(namespace=NAMESPACE)
        total = args.train_episodes + args.eval_episodes
        ok = monitor.spin_until(lambda: len(monitor.episodes) >= total, 600.0)
        monitor.destroy_node()
        codes = group.stop_all()
    rclpy.try_shutdown()
    print(f'{recording.bag_dir}: {len(monitor.episodes)} episodes; exits {codes}')
    return 0 if ok and not any(codes.values()) else 1


if __name__ == '__main__':
    raise SystemExit(main())
