"""``make demo DEMO=a3c``: A3C across node processes. One ``a3c_learner`` in ``/a3c`` and W
workers, each an env node and an ``a3c_worker`` agent node in ``/a3c/w<w>`` (separate
processes, started as ``ros2 run`` would), train slippery FrozenLake 4x4 asynchronously until
the learner's greedy policy (argmax pi, exactly evaluated from its latched parameters) is
worth the target for --patience checks in a row; then every worker evaluates that policy
greedily through its env node (the first --eval-episodes / W episodes, rounded up, each env
starts: the first to end across workers would favour short episodes), and the demo prints the
success rate beside the optimum, the policy, V, steps/s, updates/s and the staleness of the
gradients.

``--env-id CartPole-v1``: the same processes learn CartPole-v1 from its observation vectors
(``inputs: vector``, the study's A3C preset for the learner and every worker); the greedy
policy is checked by its mean return over --check-episodes seeded episodes in this process,
and evaluated through the env nodes by its mean return.
"""
from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import time

from rl_agent_node.a3c import staleness_buckets
from rl_agent_node.finite_horizon import optimal_return
from rl_agent_node.render import render_policy, render_values
from rl_bag.run_data import first_started, per_env
from rl_bringup.demo_run import counted, stepping_lines
from rl_env_node.envs.frozen_lake import FrozenLakeConfig
from rl_experiments.a2c_in_process import LakeScore
from rl_agent_node.actor_critic import ActorCriticConfig
from rl_experiments.a3c_nodes import (LearnerWatch, policy_return, read_learner, start_learner,
                                      worker_namespace, worker_parameters)
from rl_experiments.deep_rl_study import ENVS_PER_WORKER, PRESETS
from rl_runtime.launching import Launch, NodeExited, launcher_main
from rl_runtime.monitor import RunMonitor
from rl_runtime.run_launch import AGENT_STATUS, RunDescription, RunStartError, start_run
from rl_runtime.stepping import Stepping
from rl_viz.view_files import how_to_watch, write_view_files
from rl_viz.views import grid_view


# Each env's default target, patience and evaluation episodes.
TARGETS = {'FrozenLake-v1': (0.70, 3, 1000), 'CartPole-v1': (195.0, 2, 20)}
# CartPole-v1's network and optimizer, for the learner and every worker: the study's preset.
CARTPOLE_NETWORK = PRESETS[('a3c', 'CartPole-v1')][2]


def parse_args(argv):
    p = argparse.ArgumentParser(prog='a3c_demo', description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--workers', type=int, default=4, help='env + worker pairs (W)')
    p.add_argument('--envs-per-worker', type=int, default=None,
                   help="envs each worker's env node serves, its num_envs (default: 1 on "
                        "FrozenLake, the study's A3C preset's 4 on CartPole)")
    p.add_argument('--namespace', default='/a3c', help="the learner's namespace")
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--env-id', default='FrozenLake-v1', choices=tuple(TARGETS),
                   help='FrozenLake-v1 (4x4 slippery, one-hot inputs) or CartPole-v1 (its '
                        'observation vectors)')
    p.add_argument('--target', type=float, default=None,
                   help='greedy value the learner must reach (FrozenLake: exact, default '
                        '0.70; CartPole: mean return, default 195)')
    p.add_argument('--patience', type=int, default=None,
                   help='checks in a row (every --check-every versions) at the target '
                        '(default: 3 on FrozenLake, 2 on CartPole)')
    p.add_argument('--check-episodes', type=int, default=10,
                   help='CartPole: episodes of each check of the greedy policy')
    p.add_argument('--check-every', type=int, default=200)
    p.add_argument('--training-target', type=float, default=None,
                   help='CartPole: train until the mean return of the last 100 training '
                        'episodes (100 / W of each worker) reaches this, instead of the '
                        'greedy checks (Gym\'s criterion: 475)')
    p.add_argument('--max-seconds', type=float, default=900.0)
    p.add_argument('--eval-episodes', type=int, default=None,
                   help='greedy episodes through the env nodes (default: 1000 on FrozenLake, '
                        '20 on CartPole)')
    p.add_argument('--log-dir', default=os.path.join('log', 'a3c_demo'))
    args = p.parse_args(argv)
    target, patience, eval_episodes = TARGETS[args.env_id]
    args.eval_episodes = eval_episodes if args.eval_episodes is None else args.eval_episodes
    args.target = target if args.target is None else args.target
    args.patience = patience if args.patience is None else args.patience
    if args.workers < 1:
        p.error('--workers must be at least 1')
    if args.envs_per_worker is None:
        args.envs_per_worker = ENVS_PER_WORKER.get(('a3c', args.env_id), 1)
    if args.training_target is not None and args.env_id != 'CartPole-v1':
        p.error('--training-target is for CartPole-v1')
    if args.envs_per_worker < 1:
        p.error('--envs-per-worker must be at least 1')
    return args


def spin(monitors, seconds: float) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        for monitor in monitors:
            monitor.spin_once(0.005)


class A3CDemo:

    def __init__(self, args):
        self.args = args
        self.cartpole = args.env_id == 'CartPole-v1'
        self.save_path = os.path.join(args.log_dir, 'a3c_learner.npz')
        if self.cartpole:
            self.network = CARTPOLE_NETWORK
            self.shape = {'n_states': 4, 'n_actions': 2}
            self.config = ActorCriticConfig(**self.network)
            self.score = lambda watch: policy_return(
                self.config, watch.params, 4, 2, args.env_id, args.check_episodes)
            return
        self.network, self.shape, self.config = {}, {}, ActorCriticConfig()
        self.lake = FrozenLakeConfig()
        lake_score = LakeScore(self.lake)
        self.score = lambda watch: lake_score(watch.greedy_policy())
        self.exact_value = lake_score
        self.optimum = optimal_return(lake_score.model, self.lake.max_episode_steps)

    def run(self) -> int:
        args = self.args
        os.makedirs(args.log_dir, exist_ok=True)
        if os.path.exists(self.save_path):
            os.unlink(self.save_path)              # a fresh learner every run
        with contextlib.ExitStack() as stack:
            launch = stack.enter_context(Launch(args.log_dir))
            learner_monitor = RunMonitor(namespace=args.namespace)
            self.monitors = [learner_monitor]
            stack.callback(lambda: [m.destroy_node() for m in self.monitors])
            self.watch = LearnerWatch(learner_monitor, self.config, **self.shape)
            try:
                start_learner(launch, args.namespace, {'seed': args.seed,
                                                       'save_path': self.save_path,
                                                       **self.network, **self.shape})
                self.launches = [launch]
                # Training starts with the first worker: rates are over all of it.
                self.started = time.monotonic()
                for w in range(args.workers):
                    ns = worker_namespace(args.namespace, w)
                    # Each worker's env and agent log into a folder of their own.
                    worker_launch = stack.enter_context(
                        Launch(os.path.join(args.log_dir, f'w{w}')))
                    monitor = RunMonitor(namespace=ns)
                    self.monitors.append(monitor)
                    self.launches.append(worker_launch)
                    env = {'env_id': args.env_id} if self.cartpole else {}
                    env['num_envs'] = args.envs_per_worker
                    start_run(worker_launch, monitor, RunDescription(
                        ns, {'seed': args.seed + 1000 * w, **env},
                        worker_parameters(args.namespace, w, args.seed, self.network)))
                print(f'started a3c_learner in {args.namespace} and {args.workers} workers '
                      f'(env_node + agent_node) in {worker_namespace(args.namespace, 0)}..'
                      f'w{args.workers - 1} (logs in {args.log_dir}/)', flush=True)
                if not self.cartpole:   # worker 0's env: its map and where its envs stand
                    view = grid_view(worker_namespace(args.namespace, 0), self.lake.rows)
                    print(how_to_watch(view, write_view_files(view, args.log_dir)),
                          flush=True)
                self.train()
                self.evaluate()
            except (NodeExited, RunStartError) as exc:
                raise SystemExit(f'a3c_demo: {exc}') from None
            finally:
                codes = {}
                launches = getattr(self, 'launches', [launch])
                for i in reversed(range(len(launches))):
                    where = 'learner' if i == 0 else f'w{i - 1}'
                    codes.update({f'{where} {name}': code
                                  for name, code in launches[i].stop_all().items()})
                print('stopped: ' + ', '.join(f'{n} (exit {c})' for n, c in codes.items()))
        self.report_staleness()
        return 0

    def check_alive(self) -> None:
        for launch in self.launches:
            launch.check_alive()

    def workers(self):
        return self.monitors[1:]

    def stepping(self, mode: str) -> Stepping:
        """The workers' own counts of their env steps in ``mode`` (their latest diagnostics),
        all their steps over the longest one's seconds of stepping."""
        return Stepping.concurrent(counted(m, mode) for m in self.workers())

    def recent_training_returns(self) -> tuple[int, list[float]]:
        """Gym's criterion over the workers' latest episodes: the returns of each worker's
        last 100 / W (rounded up) training episodes, and that count."""
        each = math.ceil(100 / self.args.workers)
        return each, [e['return'] for m in self.workers()
                      for e in m.training_episodes()[-each:]]

    def training_solved(self) -> bool:
        each, recent = self.recent_training_returns()
        return len(recent) == each * self.args.workers \
            and sum(recent) / len(recent) >= self.args.training_target

    def train(self) -> None:
        args, watch = self.args, self.watch
        if self.cartpole:
            self.measure = f'mean of {args.check_episodes}'
            if args.training_target is not None:
                print(f'CartPole-v1 from its observation vectors: training until the last '
                      f'100 training episodes average >= {args.training_target}', flush=True)
            else:
                print(f'CartPole-v1 from its observation vectors: training until the greedy '
                      f'policy returns >= {args.target} (mean of {args.check_episodes} episodes '
                      f'in this process) at {args.patience} checks in a row', flush=True)
        else:
            self.measure = 'exact'
            print(f'FrozenLake-v1 4x4 slippery, 100-step limit: optimal success probability '
                  f'{self.optimum:.3f}; training until the greedy policy is worth >= '
                  f'{args.target} (exact) at {args.patience} checks in a row', flush=True)
        start = self.started
        checked, good, value = -1, 0, float('nan')
        last_print = start
        while True:
            spin(self.monitors, 0.25)
            self.check_alive()
            if watch.params is not None and watch.version >= checked + args.check_every:
                checked = watch.version
                value = self.score(watch)
                good = good + 1 if value >= args.target else 0
            now = time.monotonic()
            if now - last_print >= 2.0:
                status = watch.status()
                print(f'  version {watch.version:6d}  {status.get("workers_active", 0)} workers '
                      f'active  {self.stepping("train").rate_text(6)} steps/s  '
                      f'{max(watch.version, 0) / (now - start):5.0f} updates/s  staleness p50 '
                      f'{status.get("staleness_p50", 0)} p90 {status.get("staleness_p90", 0)}  '
                      f'greedy ({self.measure}) {value:.3f}', flush=True)
                last_print = now
            if (self.training_solved() if args.training_target is not None
                    else good >= args.patience):
                break
            if now - start > args.max_seconds:
                print(f'stopping training after {args.max_seconds:.0f} s (not converged)')
                break
        self.train_seconds = time.monotonic() - start
        self.train_version = watch.version
        print(f'converged: version {watch.version}, greedy ({self.measure}) {value:.3f}, after '
              f'{self.train_seconds:.1f} s', flush=True)
        if self.cartpole:
            each, recent = self.recent_training_returns()
            if recent:
                print(f'training episodes: mean return {sum(recent) / len(recent):.1f} over the '
                      f'last {each} of each worker ({len(recent)} episodes)', flush=True)

    def evaluate(self) -> None:
        """The sample: the first evaluation episodes each env starts once its worker is in
        eval mode (the episodes under way end in training mode). The steps: the workers' own
        counts, from a diagnostics message of each sent after the sample and counting an
        evaluation step (training's counts are final then)."""
        args = self.args
        for monitor in self.workers():
            monitor.set_agent_parameters(mode='eval')
        envs = [sorted({e['env_index'] for e in m.episodes}) for m in self.workers()]
        count = per_env(args.eval_episodes, sum(len(e) for e in envs))
        print(f'evaluating the greedy policy: the first {count} episodes each env starts on '
              f'{args.workers} env nodes ...', flush=True)

        def sample():
            parts = [first_started(m.evaluation_episodes(), count, e)
                     for m, e in zip(self.workers(), envs)]
            return None if None in parts else [e for part in parts for e in part]
        while sample() is None:
            spin(self.monitors, 0.05)
            self.check_alive()
        episodes = sample()
        earlier = [m.status(AGENT_STATUS) for m in self.workers()]

        def all_counted() -> bool:   # by every worker, since the sample, in eval mode
            return all(m.status(AGENT_STATUS) is not old and counted(m, 'eval').steps > 0
                       for m, old in zip(self.workers(), earlier))
        while not all_counted():
            spin(self.monitors, 0.05)
            self.check_alive()
        train, evaluation = self.stepping('train'), self.stepping('eval')
        if self.cartpole:
            returns = [e['return'] for e in episodes]
            mean = sum(returns) / len(returns)
            stderr = math.sqrt(sum((r - mean) ** 2 for r in returns)
                               / max(len(returns) - 1, 1) / len(returns))
            print(f'\ngreedy mean return  {mean:.1f} ± {stderr:.1f}  ({len(returns)} episodes, '
                  f'the first {count} each env started; ± one standard error)')
        else:
            self.report_lake(episodes, count)
        print('\n' + '\n'.join(stepping_lines(
            train, evaluation, f'the {args.workers} workers\' counts of the actions they chose: '
                               'all their steps over the longest one\'s seconds of stepping')))
        print(f'training: {self.train_version} updates in {self.train_seconds:.1f} s '
              f'({self.train_version / self.train_seconds:.0f} updates/s)', flush=True)

    def report_lake(self, episodes, count: int) -> None:
        successes = sum(e['return'] > 0 for e in episodes)
        rate = successes / len(episodes)
        stderr = math.sqrt(rate * (1 - rate) / len(episodes))
        policy = self.watch.greedy_policy()
        rows = self.lake.rows
        print('\ngreedy policy (argmax pi):')
        print(render_policy(rows, policy))
        print('\nV(s) (the critic):')
        print(render_values(rows, self.watch.values(), decimals=3))
        print(f'\ngreedy success rate  {rate:.3f} ± {stderr:.3f}  ({successes}/{len(episodes)} '
              f'episodes, the first {count} each env started; ± one standard error)')
        print(f'exact value of this policy   {self.exact_value(policy):.3f}')
        print(f'optimum (dynamic programming, 100 steps)  {self.optimum:.3f}')

    def report_staleness(self) -> None:
        learner = read_learner(self.save_path, self.config, **self.shape)
        if learner is None:
            return
        s = learner.staleness()
        print(f'staleness of the {s["count"]} applied gradients (learner version minus the '
              f'version they were computed against): mean {s["mean"]:.2f}, max {s["max"]}')
        shown = ', '.join(f'{k}: {v}' for k, v in staleness_buckets(s['histogram']).items())
        print(f'  histogram {{{shown}}}; rejected {dict(learner.rejected) or "none"}')


def main(argv=None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    return launcher_main('a3c_demo', A3CDemo(args).run)


if __name__ == '__main__':
    raise SystemExit(main())
