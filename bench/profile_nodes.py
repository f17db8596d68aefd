"""Where a lock-step run's time goes, node by node: starts env_node and agent_node (N envs),
samples both with py-spy for a few seconds and prints each node's functions by share of
samples (self and inclusive).

    pip install py-spy                       # into .venv: a profiler, not a dependency
    scripts/ros_env.sh python bench/profile_nodes.py --envs 1 --seconds 8

py-spy samples the running processes from outside (no instrumentation, so the rates are the
real ones). The share of a node's samples in `_Entities.wait` is time spent waiting for the
other node; the rest is its own work.
"""
from __future__ import annotations

import argparse
import collections
import os
import shutil
import subprocess
import sys
import tempfile
import time

from rl_runtime.launching import Launch


def shares(path: str, top: int) -> str:
    self_counts, inclusive, total = collections.Counter(), collections.Counter(), 0
    with open(path) as f:
        for line in f:
            stack, _, n = line.rstrip().rpartition(' ')
            n = int(n)
            total += n
            frames = stack.split(';')
            self_counts[frames[-1]] += n
            for frame in set(frames):
                inclusive[frame] += n
    lines = [f'{total} samples; self:']
    lines += [f'  {100 * n / total:5.1f}%  {f[:100]}' for f, n in self_counts.most_common(top)]
    lines += ['inclusive:']
    lines += [f'  {100 * n / total:5.1f}%  {f[:100]}' for f, n in inclusive.most_common(top)]
    return '\n'.join(lines)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--envs', type=int, default=1)
    p.add_argument('--seconds', type=int, default=8)
    p.add_argument('--top', type=int, default=15)
    args = p.parse_args()
    spy = shutil.which('py-spy')
    if spy is None:
        print('profile_nodes: py-spy is not installed (pip install py-spy)', file=sys.stderr)
        return 1
    os.environ.setdefault('ROS_DOMAIN_ID', str(170 + os.getpid() % 30))
    out = tempfile.mkdtemp(prefix='profile_')
    with Launch(out) as launch:
        nodes = {'env_node': launch.node('rl_env_node', 'env_node', namespace='/profile',
                                         parameters={'num_envs': args.envs}),
                 'agent_node': launch.node('rl_agent_node', 'agent_node', namespace='/profile',
                                           parameters={'q_table_every': 0})}
        time.sleep(5)    # discovery and warm-up
        samplers = [subprocess.Popen([spy, 'record', '-d', str(args.seconds), '-r', '400',
                                      '-f', 'raw', '-o', os.path.join(out, f'{name}.txt'),
                                      '--subprocesses', '-p', str(proc.pid)],
                                     stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
                    for name, proc in nodes.items()]
        for sampler in samplers:
            _, err = sampler.communicate()
            if sampler.returncode:
                print(f'profile_nodes: py-spy failed: {err.strip()[-300:]}', file=sys.stderr)
                return 1
    for name in nodes:
        print(f'== {name} ({args.envs} envs): ' + shares(os.path.join(out, f'{name}.txt'),
                                                         args.top))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
