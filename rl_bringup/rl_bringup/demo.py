"""The main job: train an agent on FrozenLake across node processes, then evaluate it.

Records the run to a rosbag2-compatible MCAP bag under ``bags/`` (the ``rl_bag`` recorder,
started first), starts ``env_node`` (``--num-envs`` environments stepped as one batch) and
``agent_node`` as separate OS processes (resolved like ``ros2 run``) with one
``--params-file``, starts the episodes once every reader is matched (so the bag holds the run
from its first step), watches training through ROS topics until the greedy policy has
converged, switches the agent to greedy evaluation through its parameter service, restarts the
episodes through the env's reset service, evaluates, prints the results beside the optimum and
beside the same training in one process with one env, and stops every process (also on
Ctrl-C, SIGTERM or SIGHUP).
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np
from ament_index_python.packages import get_package_share_directory

from rl_agent_node.algorithms import ALGORITHMS, needs_model
from rl_agent_node.finite_horizon import best_stationary_return, optimal_return, policy_return
from rl_agent_node.planning import ValueIteration, ValueIterationConfig
from rl_agent_node.render import render_policy, render_q_table, render_values
from rl_bag.launch import Recording, default_bag_name
from rl_env_node.envs.frozen_lake import FrozenLakeConfig, make_frozen_lake, tabular_model
from rl_runtime.launching import Launch, NodeExited, launcher_main, node_parameters
from rl_runtime.monitor import RunMonitor
from rl_runtime.run_launch import RunStartError, start_run

# --agent NAME (make demo DEMO=NAME) -> its parameters file in rl_bringup/config.
AGENT_PARAMS = {'frozenlake': 'frozenlake_demo.yaml', 'q_learning': 'frozenlake_demo.yaml',
                'q_network': 'q_network.yaml',
                'value_iteration': 'value_iteration.yaml',
                'policy_iteration': 'policy_iteration.yaml'}
MAPS = {'4x4': 100, '8x8': 200}   # map -> the step limit the demo gives it


def default_params_file(agent: str = 'q_learning') -> str:
    return os.path.join(get_package_share_directory('rl_bringup'), 'config',
                        AGENT_PARAMS[agent])


def parse_args(argv):
    p = argparse.ArgumentParser(prog='demo', description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--params-file', default=None,
                   help='ROS parameters for both nodes (default: the --agent one)')
    p.add_argument('--agent', choices=AGENT_PARAMS, default='q_learning',
                   help='which agent to run, with its rl_bringup/config params file')
    p.add_argument('--num-envs', type=int, default=None,
                   help='environments the env node steps as one batch (default: the file)')
    p.add_argument('--map', choices=MAPS, default=None,
                   help='built-in map, with its step limit (4x4: 100, 8x8: 200)')
    p.add_argument('--namespace', default='/demo', help='namespace of the whole run')
    p.add_argument('--eval-episodes', type=int, default=1000)
    p.add_argument('--min-train-episodes', type=int, default=1000)
    p.add_argument('--max-train-episodes', type=int, default=200000)
    p.add_argument('--tolerance', type=float, default=0.03,
                   help='converged when the greedy policy is within this of the optimum '
                        '(exactly evaluated) for --patience snapshots in a row')
    p.add_argument('--patience', type=int, default=3)
    p.add_argument('--target', type=float, default=None,
                   help='the speed criterion: exact greedy value to reach (default: 0.70 on '
                        '4x4, best stationary value - tolerance otherwise)')
    p.add_argument('--no-compare', action='store_true',
                   help='skip training the same agent in one process with one env')
    p.add_argument('--log-dir', default=os.path.join('log', 'demo'))
    p.add_argument('--bag', default=None,
                   help='record the run to bags/BAG (default: demo_<date>-<time>)')
    p.add_argument('--no-record', action='store_true', help='do not record a bag')
    return p.parse_args(argv)


class Demo:

    def __init__(self, args):
        self.args = args
        self.params_file = args.params_file or default_params_file(args.agent)
        self.agent_file = node_parameters(self.params_file, 'agent_node')
        self.env_file = node_parameters(self.params_file, 'env_node')
        self.algorithm = self.agent_file.get('algorithm', 'q_learning')
        self.env_overrides = {}
        if args.num_envs is not None:
            self.env_overrides['num_envs'] = args.num_envs
        if args.map is not None:
            self.env_overrides.update(map_name=args.map, max_episode_steps=MAPS[args.map])
        env = dict(self.env_file, **self.env_overrides)
        fields = FrozenLakeConfig.__dataclass_fields__
        self.env_config = FrozenLakeConfig(**{k: (tuple(v) if isinstance(v, list) else v)
                                              for k, v in env.items() if k in fields})
        self.num_envs = int(env.get('num_envs', 1))
        self.model = tabular_model(make_frozen_lake(self.env_config))
        self.horizon = self.env_config.max_episode_steps

    def run(self) -> int:
        args = self.args
        self.optimum = optimal_return(self.model, self.horizon)
        self.target_value = None if needs_model(self.algorithm) else self.target(self.optimum)
        recording = None if args.no_record else Recording(
            'bags', name=args.bag or default_bag_name('demo'), namespace=args.namespace,
            ready_dir=args.log_dir)
        with Launch(args.log_dir) as launch:
            monitor = RunMonitor(namespace=args.namespace)
            try:
                start_run(launch, monitor, args.namespace, params_file=self.params_file,
                          env_parameters=self.env_overrides,
                          recorder_command=recording.command() if recording else None,
                          recorder_ready=recording.matched if recording else None)
                if recording:
                    print(f'recording to {recording.bag_dir}/', flush=True)
                print(f'started env_node (x{self.num_envs}) and agent_node in {args.namespace} '
                      f'(params {self.params_file}; logs in {args.log_dir}/)', flush=True)
                return self.train_and_evaluate(launch, monitor)
            except (NodeExited, RunStartError) as exc:
                raise SystemExit(f'demo: {exc}') from None
            finally:
                monitor.destroy_node()
                codes = launch.stop_all()
                print('stopped: ' + ', '.join(f'{n} (exit {c})' for n, c in codes.items()))
                if recording is not None:
                    print(f'bag: {recording.bag_dir}/  (make info BAG={recording.bag_dir}; '
                          f'make analyze BAG={recording.bag_dir}; '
                          f'make play BAG={recording.bag_dir})')

    def train_and_evaluate(self, launch: Launch, monitor: RunMonitor) -> int:
        cfg = self.env_config
        optimum = optimal_return(self.model, self.horizon)
        print(f'FrozenLake-v1 {len(cfg.rows)}x{len(cfg.rows[0])} map, '
              f'{"slippery" if cfg.is_slippery else "deterministic"}, '
              f'{self.horizon}-step limit: optimal success probability {optimum:.3f}',
              flush=True)
        if needs_model(self.algorithm):
            self.show_plan(launch, monitor)
        else:
            self.train(launch, monitor, optimum)
        return self.evaluate(launch, monitor, optimum)

    def show_plan(self, launch: Launch, monitor: RunMonitor) -> None:
        """A planner needs no training: it planned from the model on the wire."""
        if not monitor.spin_until(lambda: monitor.q_table is not None
                                  or bool(launch.failed()), 60.0):
            raise SystemExit('demo: the planner published no Q-table within 60 s')
        launch.check_alive()
        q = monitor.q_table
        print(f'{self.algorithm}: planned from the env\'s model (received over ROS)', flush=True)
        print('utilities U(s) = max_a Q(s, a):')
        print(render_values(self.env_config.rows, q.max(axis=1)))
        print('greedy policy:')
        print(render_policy(self.env_config.rows, q.argmax(axis=1)), flush=True)

    def target(self, optimum: float) -> float:
        """The speed criterion: the issue's 0.70 on slippery 4x4, else the best stationary
        policy's exact value less the tolerance (exact search, started from the planned
        policy, which makes it seconds instead of minutes)."""
        if self.args.target is not None:
            return self.args.target
        if self.env_config.rows == FrozenLakeConfig().rows and self.horizon == 100:
            return 0.70
        plan = ValueIteration(ValueIterationConfig()).plan(self.model)
        best, _ = best_stationary_return(self.model, self.horizon, incumbent=plan.policy)
        return best - self.args.tolerance

    def train(self, launch: Launch, monitor: RunMonitor, optimum: float) -> None:
        args = self.args
        target = self.target_value
        start = time.monotonic()
        seen, good, value, reached = 0, 0, float('nan'), None
        last_print, last_steps = start, 0
        while True:
            monitor.spin_until(lambda: len(monitor.q_tables) > seen or bool(launch.failed()),
                               0.5)
            launch.check_alive()
            train = monitor.training_episodes()
            # Decisions are made per snapshot (every q_table_every training episodes), so
            # where training stops depends on episodes, not on this machine's speed.
            while seen < len(monitor.q_tables):
                value = policy_return(self.model, monitor.q_tables[seen].argmax(axis=1),
                                      self.horizon)
                seen += 1
                good = good + 1 if optimum - value <= args.tolerance else 0
                if reached is None and value >= target:
                    reached = time.monotonic() - start
            now = time.monotonic()
            if now - last_print >= 2.0 and train:
                steps = sum(e['length'] for e in train)
                print(f'  episode {len(train):7d}  running success rate '
                      f'{train[-1]["success_rate"]:.2f}  epsilon {train[-1]["epsilon"]:.3f}  '
                      f'{(steps - last_steps) / (now - last_print):8.0f} steps/s  '
                      f'greedy policy (exact) {value:.3f}', flush=True)
                last_print, last_steps = now, steps
            if len(train) >= args.min_train_episodes and good >= args.patience:
                print(f'converged after {len(train)} episodes', flush=True)
                break
            if len(train) >= args.max_train_episodes:
                print(f'stopping training at {len(train)} episodes (not converged)', flush=True)
                break
        self.nodes_seconds = reached
        self.train_steps = sum(e['length'] for e in monitor.training_episodes())
        self.train_seconds = time.monotonic() - start

    def compare_in_process(self) -> str:
        """The same agent, one env, in one process (the nodes' own code), to the same
        criterion: what the batch through ROS buys."""
        from rl_experiments.in_process import run_in_process
        algo_fields = ALGORITHMS[self.algorithm].config_cls.__dataclass_fields__
        algo_config = ALGORITHMS[self.algorithm].config_cls(**{
            k: v for k, v in self.agent_file.items() if k in algo_fields})
        every = int(self.agent_file.get('q_table_every', 100)) or 100
        start = time.monotonic()
        run = run_in_process(
            self.env_config, int(self.env_file.get('seed', 0)), self.algorithm, algo_config,
            int(self.agent_file.get('seed', 0)), self.args.max_train_episodes,
            checkpoint_every=every,
            until=lambda r: bool(r.checkpoints) and r.checkpoints[-1][1] >= self.target_value)
        seconds = time.monotonic() - start
        if not run.checkpoints or run.checkpoints[-1][1] < self.target_value:
            return f'in one process with one env: not reached within {len(run.returns)} episodes'
        return (f'in one process with one env: {seconds:.1f} s ({run.checkpoints[-1][0]} '
                f'episodes, {run.env_steps / seconds:.0f} steps/s)')

    def evaluate(self, launch: Launch, monitor: RunMonitor, optimum: float) -> int:
        args = self.args
        monitor.set_agent_parameters(mode='eval')
        monitor.reset_env()
        n0, eval_start = len(monitor.evaluation_episodes()), time.monotonic()
        print(f'evaluating the greedy policy over {args.eval_episodes} episodes ...', flush=True)
        while len(monitor.evaluation_episodes()) - n0 < args.eval_episodes:
            monitor.spin_until(lambda: False, 0.25)
            launch.check_alive()
        evals = monitor.evaluation_episodes()[n0:n0 + args.eval_episodes]
        steps = sum(e['length'] for e in evals)
        successes = sum(e['return'] > 0 for e in evals)
        rate = successes / len(evals)
        stderr = math.sqrt(rate * (1 - rate) / len(evals))
        q = monitor.q_table
        rows = self.env_config.rows
        print('\nQ-table (states x actions):')
        print(render_q_table(q))
        print('\ngreedy policy:')
        print(render_policy(rows, q.argmax(axis=1)))
        print(f'\ngreedy success rate  {rate:.3f} ± {stderr:.3f}  '
              f'({successes}/{len(evals)} episodes, {steps / (time.monotonic() - eval_start):.0f}'
              f' steps/s)')
        print(f'exact value of this policy   {policy_return(self.model, q.argmax(axis=1), self.horizon):.3f}')
        print(f'optimum (dynamic programming, {self.horizon} steps)  {optimum:.3f}')
        if not needs_model(self.algorithm):
            reached = 'not reached' if self.nodes_seconds is None else \
                f'{self.nodes_seconds:.1f} s'
            print(f'\ntime to a greedy policy worth >= {self.target_value:.3f} (exact):')
            print(f'  through the nodes, {self.num_envs} envs per batch: {reached} '
                  f'({self.train_steps} training steps, '
                  f'{self.train_steps / max(self.train_seconds, 1e-9):.0f} steps/s)')
            if not args.no_compare:
                print('  ' + self.compare_in_process(), flush=True)
        return 0


def main(argv=None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    return launcher_main('demo', Demo(args).run)


if __name__ == '__main__':
    raise SystemExit(main())
