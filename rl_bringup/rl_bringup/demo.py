"""The main job: train Q-learning on FrozenLake across two node processes, then evaluate it.

Records the run to a rosbag2-compatible MCAP bag under ``bags/`` (the ``rl_bag`` recorder,
started first), starts ``env_node`` and ``agent_node`` as separate OS processes (resolved like
``ros2 run``) with one ``--params-file``, watches training through ROS topics until the greedy policy has
converged, switches the agent to greedy evaluation through its parameter service, restarts the
episodes through the env's reset service, evaluates, prints the results beside the optimum and
stops every process.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time

import rclpy
import yaml
from ament_index_python.packages import get_package_share_directory
from rclpy.signals import SignalHandlerOptions

from rl_agent_node.algorithms import needs_model
from rl_agent_node.finite_horizon import optimal_return, policy_return
from rl_agent_node.render import render_policy, render_q_table, render_values
from rl_bag.launch import ENV_TOPICS, Recording, default_bag_name
from rl_runtime.monitor import RunMonitor
from rl_runtime.processes import ProcessGroup, node_command
from rl_env_node.envs.frozen_lake import FrozenLakeConfig, make_frozen_lake, tabular_model


# --agent NAME (make demo DEMO=NAME) -> its parameters file in rl_bringup/config.
AGENT_PARAMS = {'frozenlake': 'frozenlake_demo.yaml', 'q_learning': 'frozenlake_demo.yaml',
                'q_network': 'q_network.yaml',
                'value_iteration': 'value_iteration.yaml',
                'policy_iteration': 'policy_iteration.yaml'}


def default_params_file(agent: str = 'q_learning') -> str:
    return os.path.join(get_package_share_directory('rl_bringup'), 'config',
                        AGENT_PARAMS[agent])


def agent_algorithm(params_file: str) -> str:
    """The agent node's ``algorithm`` in a params file (the node's default if unset)."""
    with open(params_file) as f:
        doc = yaml.safe_load(f) or {}
    for key, section in doc.items():
        if key.endswith('agent_node'):
            return (section.get('ros__parameters') or {}).get('algorithm', 'q_learning')
    return 'q_learning'


def parse_args(argv):
    p = argparse.ArgumentParser(prog='demo', description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--params-file', default=None,
                   help='ROS parameters for both nodes (default: the --agent one)')
    p.add_argument('--agent', choices=AGENT_PARAMS, default='q_learning',
                   help='which agent to run, with its rl_bringup/config params file')
    p.add_argument('--namespace', default='/demo', help='namespace of the whole run')
    p.add_argument('--eval-episodes', type=int, default=1000)
    p.add_argument('--min-train-episodes', type=int, default=1000)
    p.add_argument('--max-train-episodes', type=int, default=20000)
    p.add_argument('--tolerance', type=float, default=0.03,
                   help='converged when the greedy policy is within this of the optimum '
                        '(exactly evaluated) for --patience snapshots in a row')
    p.add_argument('--patience', type=int, default=3)
    p.add_argument('--log-dir', default=os.path.join('log', 'demo'))
    p.add_argument('--bag', default=None,
                   help='record the run to bags/BAG (default: demo_<date>-<time>)')
    p.add_argument('--no-record', action='store_true', help='do not record a bag')
    return p.parse_args(argv)


class Demo:

    def __init__(self, args):
        self.args = args
        self.params_file = args.params_file or default_params_file(args.agent)
        self.algorithm = agent_algorithm(self.params_file)
        os.makedirs(args.log_dir, exist_ok=True)

    def start_nodes(self, group: ProcessGroup, recording: Recording | None = None) -> None:
        for package, exe in (('rl_env_node', 'env_node'), ('rl_agent_node', 'agent_node')):
            log = open(os.path.join(self.args.log_dir, f'{exe}.log'), 'w')
            cmd = node_command(package, exe, params_file=self.params_file,
                               namespace=self.args.namespace)
            proc = group.start(exe, cmd, stdout=log, stderr=log)
            if recording is not None and exe == 'env_node' and not recording.wait_matched(
                    ENV_TOPICS, 30.0, failed=lambda: proc.poll() is not None):
                self.check_alive(group)
                raise SystemExit('demo: the recorder did not match the env within 30 s')
        print(f'started env_node and agent_node in {self.args.namespace} '
              f'(params {self.params_file}; logs in {self.args.log_dir}/)', flush=True)

    def start_recorder(self, group: ProcessGroup) -> Recording | None:
        """The recorder goes first and the nodes wait for it, so the bag has every message;
        stop_all stops it last, after it took what was still queued."""
        if self.args.no_record:
            return None
        recording = Recording('bags', name=self.args.bag or default_bag_name('demo'),
                              namespace=self.args.namespace, ready_dir=self.args.log_dir)
        log = open(os.path.join(self.args.log_dir, 'recorder.log'), 'w')
        proc = group.start('recorder', recording.command(), stdout=log, stderr=log)
        if not recording.wait_ready(30.0, failed=lambda: proc.poll() is not None):
            self.check_alive(group)
            raise SystemExit('demo: the recorder did not get ready within 30 s')
        print(f'recording to {recording.bag_dir}/', flush=True)
        return recording

    def check_alive(self, group: ProcessGroup) -> None:
        for proc in group.failed():
            tail = open(os.path.join(self.args.log_dir, f'{proc.name}.log')).read()[-2000:]
            raise SystemExit(f'demo: {proc.name} exited with {proc.poll()}:\n{tail}')

    def run(self) -> int:
        args = self.args
        with ProcessGroup() as group:
            recording = self.start_recorder(group)
            self.start_nodes(group, recording)
            monitor = RunMonitor(namespace=args.namespace)
            try:
                return self.train_and_evaluate(group, monitor)
            finally:
                monitor.destroy_node()
                codes = group.stop_all()
                print('stopped: ' + ', '.join(f'{n} (exit {c})' for n, c in codes.items()))
                if recording is not None:
                    print(f'bag: {recording.bag_dir}/  (make info BAG={recording.bag_dir}; '
                          f'make analyze BAG={recording.bag_dir}; '
                          f'make play BAG={recording.bag_dir})')

    def train_and_evaluate(self, group: ProcessGroup, monitor: RunMonitor) -> int:
        if not monitor.spin_until(lambda: monitor.description is not None
                                  or bool(group.failed()), 30.0):
            raise SystemExit('demo: no env description within 30 s')
        self.check_alive(group)
        d = monitor.description
        env_cfg = FrozenLakeConfig(**{k: (tuple(v) if isinstance(v, list) else v)
                                      for k, v in d['parameters'].items()})
        model = tabular_model(make_frozen_lake(env_cfg))
        horizon = env_cfg.max_episode_steps
        optimum = optimal_return(model, horizon)
        print(f'{d["env_id"]} {len(env_cfg.rows)}x{len(env_cfg.rows[0])} map, '
              f'{"slippery" if env_cfg.is_slippery else "deterministic"}, '
              f'{horizon}-step limit: optimal success probability {optimum:.3f}', flush=True)

        if needs_model(self.algorithm):
            self.show_plan(group, monitor, env_cfg)
        else:
            self.train(group, monitor, model, horizon, optimum)
        return self.evaluate(group, monitor, env_cfg, model, horizon, optimum)

    def show_plan(self, group: ProcessGroup, monitor: RunMonitor, env_cfg) -> None:
        """A planner needs no training: it planned from the model on the wire."""
        if not monitor.spin_until(lambda: monitor.q_table is not None
                                  or bool(group.failed()), 60.0):
            raise SystemExit('demo: the planner published no Q-table within 60 s')
        self.check_alive(group)
        q = monitor.q_table
        print(f'{self.algorithm}: planned from the env\'s model (received over ROS)', flush=True)
        print('utilities U(s) = max_a Q(s, a):')
        print(render_values(env_cfg.rows, q.max(axis=1)))
        print('greedy policy:')
        print(render_policy(env_cfg.rows, q.argmax(axis=1)), flush=True)

    def train(self, group: ProcessGroup, monitor: RunMonitor, model, horizon: int,
              optimum: float) -> None:
        args = self.args
        # --- training, with progress, until the greedy policy is near the optimum ---
        last_print, last_steps, last_snapshot, good = time.monotonic(), 0, 0, 0
        greedy_value = float('nan')
        while True:
            monitor.spin_until(lambda: False, 0.25)
            self.check_alive(group)
            train = monitor.training_episodes()
            if monitor.q_tables_received > last_snapshot and monitor.q_table is not None:
                last_snapshot = monitor.q_tables_received
                greedy_value = policy_return(model, monitor.q_table.argmax(axis=1), horizon)
                good = good + 1 if optimum - greedy_value <= args.tolerance else 0
            now = time.monotonic()
            if now - last_print >= 2.0 and train:
                steps = sum(e['length'] for e in train)
                print(f'  episode {len(train):6d}  running success rate '
                      f'{train[-1]["success_rate"]:.2f}  epsilon {train[-1]["epsilon"]:.3f}  '
                      f'{(steps - last_steps) / (now - last_print):6.0f} steps/s  '
                      f'greedy policy (exact) {greedy_value:.3f}', flush=True)
                last_print, last_steps = now, steps
            if len(train) >= args.min_train_episodes and good >= args.patience:
                print(f'converged after {len(train)} episodes', flush=True)
                break
            if len(train) >= args.max_train_episodes:
                print(f'stopping training at {len(train)} episodes (not converged)', flush=True)
                break

    def evaluate(self, group: ProcessGroup, monitor: RunMonitor, env_cfg, model,
                 horizon: int, optimum: float) -> int:
        args = self.args
        # --- greedy evaluation through the same topics ---
        monitor.set_agent_parameters(mode='eval')
        monitor.reset_env()
        n0, eval_start = len(monitor.evaluation_episodes()), time.monotonic()
        print(f'evaluating the greedy policy over {args.eval_episodes} episodes ...', flush=True)
        while len(monitor.evaluation_episodes()) - n0 < args.eval_episodes:
            monitor.spin_until(lambda: False, 0.25)
            self.check_alive(group)
        evals = monitor.evaluation_episodes()[n0:n0 + args.eval_episodes]
        steps = sum(e['length'] for e in evals)
        successes = sum(e['return'] > 0 for e in evals)
        rate = successes / len(evals)
        stderr = math.sqrt(rate * (1 - rate) / len(evals))
        q = monitor.q_table
        print('\nQ-table (states x actions):')
        print(render_q_table(q))
        print('\ngreedy policy:')
        print(render_policy(env_cfg.rows, q.argmax(axis=1)))
        print(f'\ngreedy success rate  {rate:.3f} ± {stderr:.3f}  '
              f'({successes}/{len(evals)} episodes, {steps / (time.monotonic() - eval_start):.0f}'
              f' steps/s)')
        print(f'exact value of this policy   {policy_return(model, q.argmax(axis=1), horizon):.3f}')
        print(f'optimum (dynamic programming, {horizon} steps)  {optimum:.3f}')
        return 0


def main(argv=None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    try:
        return Demo(args).run()
    except KeyboardInterrupt:
        print('\ninterrupted; all node processes stopped', file=sys.stderr)
        return 130
    finally:
        rclpy.try_shutdown()


if __name__ == '__main__':
    raise SystemExit(main())
