"""Records bags/sample: a short real run (150 training episodes, then 50 greedy ones).

    scripts/ros_env.sh python scripts/record_sample_bag.py [--output bags/sample]

The same nodes, recorder and start as `make demo` (``rl_runtime.run_launch.start_run``: the
episodes begin once the recorder and both nodes are matched), just fewer episodes, so the bag
stays small enough to keep in git and the analysis can be tried without training first. The
agent ends its training by itself (``train_episodes``) and both nodes are seeded, so
``bag rerun bags/sample`` repeats the run exactly. Record it from a clean work tree: the bag
names the git commit it was recorded at.
"""
from __future__ import annotations

import argparse
import os
import shutil
import sys

import rclpy
from rclpy.signals import SignalHandlerOptions

from rl_bag.launch import Recording
from rl_runtime.launching import Launch, NodeExited
from rl_runtime.monitor import RunMonitor
from rl_runtime.run_launch import RunDescription, RunStartError, start_run

NAMESPACE = '/sample'
ENV = {'seed': 0}
AGENT = {'seed': 1, 'epsilon_decay': 0.97, 'learning_rate': 0.2, 'q_table_every': 25}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--output', default=os.path.join('bags', 'sample'))
    parser.add_argument('--namespace', default=NAMESPACE)
    parser.add_argument('--train-episodes', type=int, default=150)
    parser.add_argument('--eval-episodes', type=int, default=50)
    parser.add_argument('--log-dir', default=os.path.join('log', 'sample'))
    args = parser.parse_args()
    if os.path.exists(args.output):
        shutil.rmtree(args.output)
    recording = Recording(os.path.dirname(args.output) or '.',
                          name=os.path.basename(args.output), namespace=args.namespace,
                          ready_dir=args.log_dir)
    total = args.train_episodes + args.eval_episodes
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    try:
        with Launch(args.log_dir) as launch:
            monitor = RunMonitor(namespace=args.namespace)
            try:
                start_run(launch, monitor, RunDescription(
                    args.namespace, ENV, dict(AGENT, train_episodes=args.train_episodes),
                    recording=recording))

                def done() -> bool:
                    launch.check_alive()
                    return len(monitor.episodes) >= total
                ok = monitor.spin_until(done, 600.0)
            except (NodeExited, RunStartError) as exc:
                print(f'record_sample_bag: {exc}', file=sys.stderr)
                return 1
            finally:
                codes = launch.stop_all()   # the nodes' lifecycle through the monitor first
                monitor.destroy_node()
    finally:
        rclpy.try_shutdown()
    print(f'{recording.bag_dir}: {len(monitor.episodes)} episodes; exits {codes}')
    return 0 if ok and not any(codes.values()) else 1


if __name__ == '__main__':
    raise SystemExit(main())
