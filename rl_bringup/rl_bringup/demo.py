"""The main job: train an agent on FrozenLake across node processes, then evaluate it.

Records the run to a rosbag2-compatible MCAP bag under ``bags/`` (the ``rl_bag`` recorder,
started first), starts ``env_node`` (``--num-envs`` environments stepped as one batch) and
``agent_node`` as separate OS processes (resolved like ``ros2 run``) with one
``--params-file``, starts the episodes once every reader is matched (so the bag holds the run
from its first step) and watches training through ROS topics. The agent ends training by
itself: its stopping rule evaluates the greedy policy exactly every ``evaluate_every``
training episodes and stops once it has converged (or stopped improving, or at
``train_episodes``), then acts greedily with the best policy it saw. Where training stops
depends on episodes only, never on this machine's speed, so a seeded run is the same run
everywhere. The demo then samples the greedy policy: the first ``--eval-episodes`` / num_envs
(rounded up) evaluation episodes each env started, so that short episodes are not favoured
(the first to end across many envs would be mostly short ones), and stops every process, the
recorder last: the bag is closed at the end of the evaluation, and it holds what the demo
sampled (its recorder keeps ``eval_per_env`` in the run metadata, so ``analyze`` prints the
same success rate). Only then does it print the results beside the optimum and time
the same training in one process with one env, with nothing else running. Ctrl-C, SIGTERM or
SIGHUP stop every process too. A recorder that ends because its disk is full (its bag closed
at what was on disk) stops nothing: the demo says in one line that the bag ended early and
trains and evaluates on without it.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time

from ament_index_python.packages import get_package_share_directory

from rl_agent_node.algorithms import ALGORITHMS, needs_model
from rl_agent_node.finite_horizon import optimal_return, policy_return
from rl_agent_node.planning import best_stationary
from rl_agent_node.render import render_policy, render_q_table, render_values
from rl_bag.run_data import per_env
from rl_env_node.envs.frozen_lake import FrozenLakeConfig, make_frozen_lake, tabular_model
from rl_bringup.demo_run import (agent_stepping, counted, greedy_sample, run_recorded,
                                 stepping_lines)
from rl_runtime.launching import Launch, launcher_main, node_parameters
from rl_viz.view_files import how_to_watch, write_view_files
from rl_viz.views import grid_view
from rl_runtime.monitor import RunMonitor
from rl_runtime.run_launch import AGENT_STATUS, RunDescription
from rl_runtime.stepping import Stepping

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
    p.add_argument('--eval-episodes', type=int, default=1000,
                   help='greedy episodes to sample: the first N / num_envs (rounded up) each '
                        'env starts')
    rule = p.add_argument_group('the agent\'s stopping rule (default: the params file)')
    rule.add_argument('--min-train-episodes', type=int, default=None,
                      help='training episodes before the rule may stop training')
    rule.add_argument('--max-train-episodes', type=int, default=None,
                      help='the training budget (the agent\'s train_episodes)')
    rule.add_argument('--tolerance', type=float, default=None,
                      help='converged: the greedy policy\'s exact value >= (1 - tolerance) x '
                           'the best stationary value, for --patience evaluations in a row')
    rule.add_argument('--patience', type=int, default=None)
    p.add_argument('--target', type=float, default=None,
                   help='the speed criterion: exact greedy value to reach (default: 0.70 on '
                        '4x4, the best stationary value - 0.03 otherwise)')
    p.add_argument('--no-compare', action='store_true',
                   help='skip training the same agent in one process with one env')
    p.add_argument('--log-dir', default=os.path.join('log', 'demo'))
    p.add_argument('--bag', default=None,
                   help='record the run to bags/BAG (default: demo_<date>-<time>)')
    p.add_argument('--no-record', action='store_true', help='do not record a bag')
    return p.parse_args(argv)


# --option -> the agent parameter it sets (None: the params file's value stands).
RULE_OPTIONS = {'min_train_episodes': 'min_train_episodes',
                'max_train_episodes': 'train_episodes',
                'tolerance': 'stop_tolerance', 'patience': 'stop_patience'}
DEFAULT_BUDGET = 20000   # training episodes, when the params file sets neither rule nor budget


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
        self.per_env = per_env(args.eval_episodes, self.num_envs)
        self.model = tabular_model(make_frozen_lake(self.env_config))
        self.horizon = self.env_config.max_episode_steps
        self.planner = needs_model(self.algorithm)
        self.agent_overrides = {option: getattr(args, name) for name, option in
                                RULE_OPTIONS.items() if getattr(args, name) is not None}
        if self.planner:   # nothing to train: every episode is an evaluation episode
            self.agent_overrides.update(mode='eval', train_episodes=0)
        agent = dict(self.agent_file, **self.agent_overrides)
        self.stop_rule = agent.get('stop_rule', 'none')
        if not self.planner and self.stop_rule == 'none' and not agent.get('train_episodes'):
            self.agent_overrides['train_episodes'] = DEFAULT_BUDGET

    def run(self) -> int:
        args = self.args
        self.optimum = optimal_return(self.model, self.horizon)
        if not self.planner:
            # Computed once here (the agent would otherwise compute it again at start-up).
            self.best, _ = best_stationary(self.model, self.horizon)
            if self.stop_rule != 'none':
                self.agent_overrides.setdefault('stop_optimum', self.best)
            self.target_value = self.target()
        view = grid_view(args.namespace, self.env_config.rows)

        def body(launch: Launch, monitor: RunMonitor) -> None:
            print(how_to_watch(view, write_view_files(view, args.log_dir)), flush=True)
            self.train_and_evaluate(launch, monitor)
        run_recorded('demo', args, RunDescription(
            args.namespace, self.env_overrides, self.agent_overrides,
            params_file=self.params_file),
            f'started env_node (x{self.num_envs}) and agent_node in {args.namespace} '
            f'(params {self.params_file}; logs in {args.log_dir}/)', self.per_env, body)
        self.report()
        return 0

    def train_and_evaluate(self, launch: Launch, monitor: RunMonitor) -> None:
        cfg = self.env_config
        print(f'FrozenLake-v1 {len(cfg.rows)}x{len(cfg.rows[0])} map, '
              f'{"slippery" if cfg.is_slippery else "deterministic"}, '
              f'{self.horizon}-step limit: optimal success probability {self.optimum:.3f}'
              + ('' if self.planner else f', best stationary policy {self.best:.3f}'),
              flush=True)
        if self.planner:
            self.show_plan(launch, monitor)
        else:
            self.train(launch, monitor)
        self.evaluate(launch, monitor)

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

    def target(self) -> float:
        """The speed criterion: 0.70 on slippery 4x4, else the best stationary
        policy's exact value less 0.03."""
        if self.args.target is not None:
            return self.args.target
        if self.env_config.rows == FrozenLakeConfig().rows and self.horizon == 100:
            return 0.70
        return self.best - 0.03

    def train(self, launch: Launch, monitor: RunMonitor) -> None:
        """Watches training until the agent ends it (its first evaluation episode)."""
        target = self.target_value
        start = time.monotonic()
        seen, value, reached = 0, float('nan'), None
        last_print, last_count = start, Stepping()
        while not monitor.evaluation_episodes():
            monitor.spin_until(lambda: len(monitor.q_tables) > seen or bool(launch.failed())
                               or bool(monitor.evaluation_episodes()), 0.5)
            launch.check_alive()
            while seen < len(monitor.q_tables):   # the exact value of every snapshot
                value = policy_return(self.model, monitor.q_tables[seen].argmax(axis=1),
                                      self.horizon)
                seen += 1
                if reached is None and value >= target:
                    reached = time.monotonic() - start
            train = monitor.training_episodes()
            now = time.monotonic()
            if now - last_print >= 2.0 and train:
                count = counted(monitor, 'train')
                print(f'  episode {len(train):7d}  running success rate '
                      f'{train[-1]["success_rate"]:.2f}  epsilon {train[-1]["epsilon"]:.3f}  '
                      f'{count.since(last_count).rate_text(8)} steps/s  '
                      f'greedy policy (exact) {value:.3f}', flush=True)
                last_print, last_count = now, count
        self.nodes_seconds = reached
        # The reason reaches us with the agent's next diagnostics (once a period).
        monitor.spin_until(lambda: bool(monitor.status(AGENT_STATUS).get('stop_reason'))
                           or self.stop_rule == 'none', 5.0)
        status = monitor.status(AGENT_STATUS)
        if status.get('stop_reason'):
            print(f'training stopped ({status["stop_reason"]}) after '
                  f'{status["stop_episodes"]} training episodes; the agent acts with '
                  f'the best policy it evaluated (after {status["best_episodes"]} episodes, '
                  f'exact value {status["best_value"]:.3f})', flush=True)
        else:
            print(f'training ended after {len(monitor.training_episodes())} episodes',
                  flush=True)

    def compare_in_process(self) -> str:
        """The same agent, one env, in one process (the nodes' own code), to the same
        criterion: what the batch through ROS buys."""
        from rl_experiments.in_process import run_in_process
        algo_fields = ALGORITHMS[self.algorithm].config_cls.__dataclass_fields__
        algo_config = ALGORITHMS[self.algorithm].config_cls(**{
            k: v for k, v in self.agent_file.items() if k in algo_fields})
        every = int(self.agent_file.get('q_table_every', 100)) or 100
        budget = int(dict(self.agent_file, **self.agent_overrides).get('train_episodes')
                     or DEFAULT_BUDGET)
        start = time.monotonic()
        run = run_in_process(
            self.env_config, int(self.env_file.get('seed', 0)), self.algorithm, algo_config,
            int(self.agent_file.get('seed', 0)), budget, checkpoint_every=every,
            until=lambda r: bool(r.checkpoints) and r.checkpoints[-1][1] >= self.target_value)
        seconds = time.monotonic() - start
        if not run.checkpoints or run.checkpoints[-1][1] < self.target_value:
            return f'in one process with one env: not reached within {len(run.returns)} episodes'
        return (f'in one process with one env: {seconds:.1f} s ({run.checkpoints[-1][0]} '
                f'episodes; training: '
                f'{Stepping.of_counter(run.algo_core.stepping, "train").text()})')

    def evaluate(self, launch: Launch, monitor: RunMonitor) -> None:
        """Waits for the greedy sample (demo_run.greedy_sample) and keeps what the report
        needs."""
        self.evals = greedy_sample(launch, monitor, self.per_env, self.num_envs)
        self.train_stepping, self.eval_stepping = agent_stepping(launch, monitor)
        self.q = monitor.q_table
        self.train_episodes = len(monitor.training_episodes())
        self.stop_episodes = monitor.status(AGENT_STATUS).get('stop_episodes')

    def report(self) -> None:
        """The results, printed with every process stopped."""
        args, evals, q = self.args, self.evals, self.q
        successes = sum(e['return'] > 0 for e in evals)
        rate = successes / len(evals)
        stderr = math.sqrt(rate * (1 - rate) / len(evals))
        print('\nQ-table (states x actions):')
        print(render_q_table(q, terminal=self.model.terminal))
        print('\ngreedy policy:')
        print(render_policy(self.env_config.rows, q.argmax(axis=1)))
        print(f'\ngreedy success rate  {rate:.3f} ± {stderr:.3f}  '
              f'({successes}/{len(evals)} episodes, the first {self.per_env} each env '
              f'started; ± one standard error)')
        print(f'exact value of this policy   '
              f'{policy_return(self.model, q.argmax(axis=1), self.horizon):.3f}')
        print(f'optimum (dynamic programming, {self.horizon} steps)  {self.optimum:.3f}')
        if self.planner:
            print('\n'.join(stepping_lines(None, self.eval_stepping)))
            return
        print(f'best stationary policy ({self.horizon} steps)  {self.best:.3f}')
        stop = '' if not self.stop_episodes else \
            (f' ({self.stop_episodes} when the rule stopped training; those then under way '
             'ended in training mode)')
        print(f'training episodes    {self.train_episodes}{stop}')
        print('\n'.join(stepping_lines(self.train_stepping, self.eval_stepping)))
        reached = 'not reached' if self.nodes_seconds is None else \
            f'{self.nodes_seconds:.1f} s'
        print(f'\ntime to a greedy policy worth >= {self.target_value:.3f} (exact):')
        print(f'  through the nodes, {self.num_envs} envs per batch: {reached} '
              f'(training: {self.train_stepping.text()})')
        if not args.no_compare:
            print('  ' + self.compare_in_process(), flush=True)


def main(argv=None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    return launcher_main('demo', Demo(args).run)


if __name__ == '__main__':
    raise SystemExit(main())
