"""``make demo DEMO=ppo`` (or ``DEMO=dqn``): a deep learner trains a Gymnasium env across node
processes, to the env's reward threshold, then is evaluated greedily.

Records the run to a bag under ``bags/`` (the recorder started first), starts ``env_node``
(``--num-envs`` envs stepped as one batch) and ``agent_node`` as separate OS processes with
the ``--agent``'s parameters file (``rl_bringup/config``), and starts the episodes once every
reader is matched. The agent ends training by itself (``train_until_solved``): once the mean
return of its last ``stats_window`` training episodes reaches ``solved_return`` (CartPole-v1:
475, Gymnasium's threshold), or at its ``train_episodes`` budget, it acts greedily. That is
decided on episodes alone, so a seeded run stops at the same episode every time, and at the
same episode as the same run in one process. The demo then samples the greedy policy (the
first ``--eval-episodes`` / num_envs, rounded up, evaluation episodes each env started), stops
every process, the recorder last, and prints what training took and the evaluation; then,
unless ``--no-compare``, trains the same learner with the same seeds in one process (the
nodes' own env and agent code, ``rl_experiments.in_process``) and says whether it was the same
run. Ctrl-C, SIGTERM or SIGHUP stop every process.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np
from ament_index_python.packages import get_package_share_directory

from rl_agent_node.algorithms import ALGORITHMS
from rl_bag.run_data import per_env
from rl_bringup.demo_run import (agent_stepping, counted, greedy_sample, run_recorded,
                                 stepping_lines)
from rl_runtime.launching import Launch, launcher_main, node_parameters
from rl_runtime.monitor import RunMonitor
from rl_runtime.run_launch import AGENT_STATUS, RunDescription
from rl_runtime.stepping import Stepping

# --agent NAME (make demo DEMO=NAME) -> its parameters file in rl_bringup/config.
AGENT_PARAMS = {'ppo': 'ppo_cartpole.yaml', 'dqn': 'dqn_cartpole.yaml'}


def default_params_file(agent: str = 'ppo') -> str:
    return os.path.join(get_package_share_directory('rl_bringup'), 'config',
                        AGENT_PARAMS[agent])


def parse_args(argv):
    p = argparse.ArgumentParser(prog='deep_demo', description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--agent', choices=AGENT_PARAMS, default='ppo',
                   help='which learner to run, with its rl_bringup/config params file')
    p.add_argument('--params-file', default=None,
                   help='ROS parameters for both nodes (default: the --agent one)')
    p.add_argument('--num-envs', type=int, default=None,
                   help='envs the env node steps as one batch (default: the file\'s)')
    p.add_argument('--namespace', default='/deep', help='namespace of the whole run')
    p.add_argument('--eval-episodes', type=int, default=32,
                   help='greedy episodes to sample: the first N / num_envs (rounded up) each '
                        'env starts')
    p.add_argument('--no-compare', action='store_true',
                   help='skip training the same learner in one process')
    p.add_argument('--log-dir', default=os.path.join('log', 'deep_demo'))
    p.add_argument('--bag', default=None,
                   help='record the run to bags/BAG (default: deep_demo_<date>-<time>)')
    p.add_argument('--no-record', action='store_true', help='do not record a bag')
    return p.parse_args(argv)


def mean_and_error(values) -> tuple[float, float]:
    """The mean and its standard error."""
    values = np.asarray(values, dtype=np.float64)
    error = float(values.std(ddof=1) / math.sqrt(values.size)) if values.size > 1 else 0.0
    return float(values.mean()), error


class DeepDemo:

    def __init__(self, args):
        self.args = args
        self.params_file = args.params_file or default_params_file(args.agent)
        self.agent_file = node_parameters(self.params_file, 'agent_node')
        self.env_file = node_parameters(self.params_file, 'env_node')
        self.env_overrides = {} if args.num_envs is None else {'num_envs': args.num_envs}
        self.num_envs = int(dict(self.env_file, **self.env_overrides).get('num_envs', 1))
        self.env_id = self.env_file.get('env_id', 'CartPole-v1')
        self.algorithm = self.agent_file.get('algorithm', 'ppo')
        self.target = float(self.agent_file.get('solved_return', 0.0))
        self.window = int(self.agent_file.get('stats_window', 100))
        self.per_env = per_env(args.eval_episodes, self.num_envs)

    def run(self) -> int:
        args = self.args

        def body(launch: Launch, monitor: RunMonitor) -> None:
            self.train(launch, monitor)
            self.evaluate(launch, monitor)
        run_recorded('deep_demo', args, RunDescription(
            args.namespace, self.env_overrides, params_file=self.params_file),
            f'started env_node ({self.env_id} x{self.num_envs}) and agent_node '
            f'({self.algorithm}) in {args.namespace} (params {self.params_file}; '
            f'logs in {args.log_dir}/)', self.per_env, body)
        self.report()
        return 0

    def last_mean(self, episodes: list[dict]) -> float | None:
        if len(episodes) < self.window:
            return None
        return float(np.mean([e['return'] for e in episodes[-self.window:]]))

    def train(self, launch: Launch, monitor: RunMonitor) -> None:
        """Watches training until the agent ends it (its first evaluation episode)."""
        print(f'{self.env_id}: training until the mean return of the last {self.window} '
              f'training episodes is >= {self.target:g}', flush=True)
        start = last_print = time.monotonic()
        last_count = Stepping()
        arrived = []    # (training episodes received, when), every quarter of a second
        while not monitor.evaluation_episodes():
            monitor.spin_until(lambda: bool(monitor.evaluation_episodes())
                               or bool(launch.failed()), 0.25)
            launch.check_alive()
            train = monitor.training_episodes()
            mean = self.last_mean(train)
            now = time.monotonic()
            arrived.append((len(train), now))
            if now - last_print >= 2.0 and train:
                count = counted(monitor, 'train')
                print(f'  episode {len(train):6d}  last-{self.window} mean return '
                      f'{"-" if mean is None else f"{mean:7.1f}"}  '
                      f'{count.since(last_count).rate_text(7)} steps/s', flush=True)
                last_print, last_count = now, count
        self.train_seconds = time.monotonic() - start
        # The training episodes the agent's decision saw (its diagnostics, once a second):
        # those under way at the switch end later, still flagged training.
        monitor.spin_until(lambda: monitor.status(AGENT_STATUS).get('solved_episodes', 0) > 0
                           or bool(launch.failed()), 3.0)
        solved = int(monitor.status(AGENT_STATUS).get('solved_episodes', 0))
        self.solved = solved > 0
        train = monitor.training_episodes()
        self.trained = train[:solved] if self.solved else train
        if self.solved:   # until the episode that solved it was in
            self.train_seconds = next((t for n, t in arrived if n >= solved),
                                      time.monotonic()) - start
        self.train_steps = sum(e['length'] for e in self.trained)
        print(f'training ended after {len(self.trained)} training episodes' +
              (f' (solved: last-{self.window} mean return {self.last_mean(self.trained):.1f})'
               if self.solved else ' (the budget, not solved)'), flush=True)

    def evaluate(self, launch: Launch, monitor: RunMonitor) -> None:
        self.evals = greedy_sample(launch, monitor, self.per_env, self.num_envs)
        self.train_stepping, self.eval_stepping = agent_stepping(launch, monitor)

    def report(self) -> None:
        """The results, printed with every process stopped."""
        returns = [e['return'] for e in self.evals]
        mean, error = mean_and_error(returns)
        print(f'\ngreedy mean return   {mean:.1f} ± {error:.1f}  (min {min(returns):g}, '
              f'{len(returns)} episodes, the first {self.per_env} each env started; '
              f'± one standard error)')
        print(f'training episodes    {len(self.trained)} ({self.train_steps} env steps in them)')
        print('\n'.join(stepping_lines(self.train_stepping, self.eval_stepping)))
        reached = f'{self.train_seconds:.1f} s' if self.solved else 'not reached'
        print(f'\ntime to a last-{self.window} mean return >= {self.target:g}:')
        print(f'  through the nodes, {self.num_envs} envs per batch: {reached} '
              f'(training: {self.train_stepping.text()})', flush=True)
        if not self.args.no_compare:
            print('  ' + self.compare_in_process(), flush=True)

    def compare_in_process(self) -> str:
        """The same learner, envs and seeds in one process: the nodes' own code, so the same
        run, step for step, without the messages."""
        from rl_env_node.envs.gym_env import GymConfig
        from rl_experiments.in_process import run_in_process

        def config_of(config_cls, values):   # the fields of config_cls the file sets
            return config_cls(**{k: v for k, v in values.items()
                                 if k in config_cls.__dataclass_fields__})
        config = config_of(ALGORITHMS[self.algorithm].config_cls, self.agent_file)
        start = time.monotonic()
        run = run_in_process(config_of(GymConfig, self.env_file),
                             int(self.env_file.get('seed', 0)), self.algorithm,
                             config, int(self.agent_file.get('seed', 0)),
                             int(self.agent_file.get('train_episodes') or 0),
                             num_envs=self.num_envs, env_id=self.env_id,
                             solved_return=self.target, stats_window=self.window)
        seconds = time.monotonic() - start
        # The loop in one process stops at the switch to evaluation; through the nodes the
        # episodes then under way end too, flagged training: compare as far as it went.
        same = run.returns == [e['return'] for e in self.trained][:len(run.returns)]
        state = 'reached' if run.algo_core.solved_at else 'not reached'
        return (f'in one process, {self.num_envs} envs per batch: {state} in {seconds:.1f} s '
                f'({len(run.returns)} training episodes, {sum(run.lengths)} env steps in them; '
                f'training: {Stepping.of_counter(run.algo_core.stepping, "train").text()}); '
                f'the same episodes as through the nodes: {"yes" if same else "NO"}')


def main(argv=None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    return launcher_main('deep_demo', DeepDemo(args).run)


if __name__ == '__main__':
    raise SystemExit(main())
