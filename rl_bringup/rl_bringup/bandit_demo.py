"""The bandit demo: one strategy against a K-armed bandit across two node processes.

Records the run to a rosbag2-compatible MCAP bag under ``bags/`` (the ``rl_bag`` recorder,
started first; ``--no-record`` skips it), starts ``env_node`` serving ``Bandit-v0`` and
``agent_node`` running the chosen strategy (each resolved like ``ros2 run``, one
``--params-file``), shows the env's truthful cumulative regret while the episode of T pulls
runs, and ends with a table: pulls per arm, the agent's estimate beside the true value of every
arm, the final regret beside the Lai-Robbins and UCB1 bounds, and the same seeds run in-process
(the same classes, no ROS) for comparison. ``bag analyze`` sums the bag up as a bandit run
(regret beside the Lai-Robbins figure, from the env's ``arm_values``).

The demo is an observer that knows the instance it asked for: it takes the true theta from the
parameters it gives the env node (rebuilt in-process), never from the agent, which only ever
sees its rewards.
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time

import numpy as np
import yaml
from ament_index_python.packages import get_package_share_directory

from rl_agent_node.agent_node import AgentNodeConfig
from rl_agent_node.bandits import STRATEGIES
from rl_agent_node.bandits.bounds import lai_robbins, ucb1_bound
from rl_bag.launch import Recording, default_bag_name
from rl_bringup.bandit_nodes import BanditNodes, NodeFailed, bandit_monitor, optimal_share
from rl_experiments.bandit_runs import PRESETS, run_bandits
from rl_env_node.envs.bandit import BanditConfig
from rl_core.config import ConfigError, build_configs
from rl_runtime.launching import launcher_main, node_parameters
from rl_runtime.monitor import ActionCounts, RegretRows, RunMonitor
from rl_viz.view_files import how_to_watch, write_view_files
from rl_viz.views import View


def default_params_file() -> str:
    return os.path.join(get_package_share_directory('rl_bringup'), 'config',
                        'bandit_demo.yaml')


def parse_args(argv):
    p = argparse.ArgumentParser(prog='bandit_demo', description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--strategy', default='ucb1',
                   help=f'one of: {", ".join(PRESETS)} (default ucb1)')
    p.add_argument('--params-file', default=None,
                   help='ROS parameters of both nodes (default: rl_bringup bandit_demo.yaml)')
    p.add_argument('--horizon', type=int, default=None, help='pulls T (overrides the file)')
    p.add_argument('--env', action='append', default=[], metavar='NAME=VALUE',
                   help='an env node parameter, e.g. --env drift=0.01 (repeatable)')
    p.add_argument('--agent', action='append', default=[], metavar='NAME=VALUE',
                   help='an agent node parameter, e.g. --agent epsilon=0.05 (repeatable)')
    p.add_argument('--namespace', default='/bandit_demo', help='namespace of the whole run')
    p.add_argument('--log-dir', default=os.path.join('log', 'bandit_demo'))
    p.add_argument('--timeout', type=float, default=600.0, help='seconds for the episode')
    p.add_argument('--bag', default=None,
                   help='record the run to bags/BAG (default: bandit_<date>-<time>)')
    p.add_argument('--no-record', action='store_true', help='do not record a bag')
    return p.parse_args(argv)


def _assignments(items: list[str], flag: str) -> dict:
    out = {}
    for item in items:
        name, sep, value = item.partition('=')
        if not sep or not name:
            raise SystemExit(f'bandit_demo: {flag} takes NAME=VALUE, got {item!r}')
        out[name.strip()] = yaml.safe_load(value)
    return out


class BanditDemo:

    def __init__(self, args):
        self.args = args
        if args.strategy not in PRESETS:
            raise ConfigError('strategy', f'{args.strategy!r} is not one of '
                                          f'{", ".join(PRESETS)}')
        self.params_file = args.params_file or default_params_file()
        self.algorithm, preset = PRESETS[args.strategy]
        self.env_overrides = _assignments(args.env, '--env')
        if args.horizon is not None:
            self.env_overrides['horizon'] = args.horizon
        self.agent_overrides = dict(preset, algorithm=self.algorithm,
                                    **_assignments(args.agent, '--agent'))
        env = dict(node_parameters(self.params_file, 'env_node'), **self.env_overrides)
        agent = dict(node_parameters(self.params_file, 'agent_node'), **self.agent_overrides)
        if env.get('env_id', 'Bandit-v0') != 'Bandit-v0':
            raise SystemExit(f'bandit_demo: the params file serves {env["env_id"]}, '
                             f'not Bandit-v0')
        fields = {f.name for f in dataclasses.fields(BanditConfig)}
        self.env_config = BanditConfig(**{k: (tuple(v) if isinstance(v, list) else v)
                                          for k, v in env.items() if k in fields})
        self.env_seed = int(env.get('seed', 0))
        self.agent_seed = int(agent.get('seed', 0))
        node_fields = {f.name for f in dataclasses.fields(AgentNodeConfig)}
        self.agent_parameters = {k: v for k, v in agent.items() if k not in node_fields}
        # Checked here as the agent node would (it checks again): the in-process twin needs it.
        build_configs([STRATEGIES[self.algorithm][0]], self.agent_parameters, 'agent_node')

    def run(self) -> int:
        cfg, args = self.env_config, self.args
        theta_text = ' '.join(f'{v:g}' for v in cfg.probs) if cfg.probs else \
            f'drawn from env seed {self.env_seed}'
        print(f'{cfg.arms}-armed {cfg.distribution} bandit, {cfg.horizon} pulls'
              f'{f", drift {cfg.drift}" if cfg.drift else ""}; theta {theta_text}\n'
              f'strategy {args.strategy} ({self.algorithm}'
              f'{", " if self.agent_parameters else ""}'
              f'{", ".join(f"{k}={v}" for k, v in self.agent_parameters.items())}); '
              f'env seed {self.env_seed}, agent seed {self.agent_seed}', flush=True)
        # The same run in-process: the true theta and the run to compare with.
        local = run_bandits(cfg, self.algorithm, self.agent_parameters, [self.env_seed],
                            agent_seeds=[self.agent_seed])
        theta0 = local.theta0[0]
        lr = lai_robbins(theta0, cfg.horizon, cfg.distribution, cfg.reward_std)
        recording = None if args.no_record else Recording(
            'bags', name=args.bag or default_bag_name('bandit', 'bags'), namespace=args.namespace,
            ready_dir=args.log_dir)
        monitor = bandit_monitor(namespace=args.namespace)
        start = time.monotonic()
        try:
            with BanditNodes(monitor, args.log_dir, namespace=args.namespace,
                             params_file=self.params_file, env_parameters=self.env_overrides,
                             agent_parameters=self.agent_overrides,
                             recording=recording) as nodes:
                nodes.start()
                if recording is not None:
                    print(f'recording to {recording.bag_dir}/', flush=True)
                print(f'started env_node and agent_node in {args.namespace} '
                      f'(params {self.params_file}; logs in {args.log_dir}/)', flush=True)
                view = View(args.namespace, 'bandit', cfg.arms)
                print(how_to_watch(view, write_view_files(view, args.log_dir)), flush=True)
                run = nodes.wait_episode(args.timeout, on_progress=self.progress(start, theta0),
                                         period=1.0)
                codes = nodes.stop()
        except NodeFailed as exc:
            print(f'bandit_demo: {exc.name} exited with {exc.code}:\n{exc.log.rstrip()}',
                  file=sys.stderr)
            return exc.code or 1
        finally:
            monitor.destroy_node()
        t0, n0 = getattr(self, 'first_seen', (start, 0))
        rate = (cfg.horizon - n0) / max(time.monotonic() - t0, 1e-9)
        print('stopped: ' + ', '.join(f'{n} (exit {c})' for n, c in codes.items()))
        self.table(run, local, theta0, lr, rate)
        if recording is not None:
            print(f'bag: {recording.bag_dir}/  (make analyze BAG={recording.bag_dir})')
        return 0

    def progress(self, start: float, theta0: np.ndarray):
        cfg = self.env_config

        first = []    # (time, pulls) when pulls were first seen: rates leave start-up out

        def show(m: RunMonitor) -> None:
            regret, counts = m.handler(RegretRows), m.handler(ActionCounts).counts
            t, now = int(regret.pulls[0]), time.monotonic()
            if t == 0:
                return
            if not first:
                first.append((now, t))
                self.first_seen = first[0]
            t0, n0 = first[0]
            rate = f'{(t - n0) / (now - t0):5.0f}' if now > t0 else '    -'
            lr = lai_robbins(theta0, max(t, 2), cfg.distribution, cfg.reward_std)
            counts = '' if counts is None else '  N ' + ' '.join(map(str, counts[0]))
            print(f'  pull {t:7d}/{cfg.horizon}  cumulative regret {regret.cumulative[0]:8.2f}'
                  f'  (Lai-Robbins {lr:6.1f})  optimal pulls {100 * optimal_share(regret):5.1f}%'
                  f'  {rate} pulls/s{counts}', flush=True)
        return show

    def table(self, run, local, theta0, lr, rate) -> None:
        cfg = self.env_config
        theta_end = local.theta[0]
        best = theta0 == theta0.max()
        drift = cfg.drift > 0
        print(f'\n arm  {"theta at start" if drift else "true theta":>14}'
              f'{"  theta at end" if drift else ""}  estimate Q  pulls N')
        for a in range(cfg.arms):
            mark = '*' if best[a] else ' '
            print(f' {a:3d}{mark} {theta0[a]:14.3f}'
                  f'{f"{theta_end[a]:14.3f}" if drift else ""}  {run.q[a]:10.3f}  '
                  f'{run.counts[a]:7d}')
        print(' (* an optimal arm at the start)')
        regret = run.cumulative_regret[-1]
        print(f'\nfinal cumulative regret {regret:.2f} after {cfg.horizon} pulls '
              f'({100 * run.optimal.mean():.1f}% of them optimal; {rate:.0f} pulls/s through '
              f'the nodes)')
        print(f'Lai-Robbins asymptotic lower bound at T: {lr:.1f}', end='')
        if cfg.distribution == 'bernoulli':
            print(f';  UCB1 finite-time bound (Auer et al. 2002): '
                  f'{ucb1_bound(theta0, cfg.horizon):.0f}')
        else:
            print()
        same = (np.array_equal(run.counts, local.counts[0])
                and abs(regret - local.final_regret[0]) < 1e-6)
        print(f'the same seeds in-process: regret {local.final_regret[0]:.2f} '
              f'({"identical pulls per arm and regret" if same else "DIFFERENT"})')


def main(argv=None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        demo = BanditDemo(args)
    except ConfigError as exc:
        print(f'bandit_demo: {exc}', file=sys.stderr)
        return 2
    return launcher_main('bandit_demo', demo.run)


if __name__ == '__main__':
    raise SystemExit(main())
