"""``make bench`` (after bench/lockstep.py): seconds each list verb and lifecycle verb of
``scripts/ros2`` takes, with the graph daemon warm and cold, against a running env node and
agent node (which train: two busy processes), and warm again beside ``--busy`` more busy
loops (``yes > /dev/null``, as a loaded machine has them).

cold: no daemon runs; the call discovers the graph itself (and starts the daemon for the
      next call, as ros2cli does; it is stopped again before the next cold call).
warm: the daemon has watched the graph for longer than the verbs' --min-wait, and a first,
      untimed call has waited for its graph to settle (on a loaded host the daemon may find
      the running nodes later than --min-wait after its start).
Each figure is the median of --repeats calls, timed from the command's start to its exit:
scripts/ros2 with its environment script, as a user runs it, and (warm_installed_s) the
installed executable in an environment already set up (what `ros2 run rl_tools topic list`
runs, and the daemon's share of a call); with each, the CPU seconds the call used (its
processes' user + system time). The table is printed and merged into results/bench.json under
"graph_verbs", with the load averages. Nothing is asserted.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

from rl_runtime.isolation import isolated_environment
from rl_runtime.launching import Launch, exit_on_stop, resolve_executable
from rl_tools import daemon
from rl_tools.graph import MIN_WAIT

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import performance_page  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ROS2 = os.path.join(ROOT, 'scripts', 'ros2')
VERBS = (('topic', 'list'), ('node', 'list'), ('service', 'list'), ('param', 'list'),
         ('lifecycle', 'nodes'), ('lifecycle', 'get', '/bench/env_node'))


def timed(env, *command, installed: bool = False) -> tuple[float, float]:
    """(seconds, CPU seconds) of one call."""
    program = [resolve_executable('rl_tools', command[0]), *command[1:]] if installed else \
        [ROS2, *command]
    start, cpu = time.monotonic(), os.times()
    result = subprocess.run(program, env=env, capture_output=True, text=True, timeout=120)
    if result.returncode != 0:
        raise RuntimeError(f'{" ".join(command)}: {result.stderr}')
    used = os.times()
    return (time.monotonic() - start, used.children_user - cpu.children_user
            + used.children_system - cpu.children_system)


def medians(calls) -> tuple[float, float]:
    """(median seconds, median CPU seconds) of (seconds, CPU seconds) pairs."""
    return statistics.median(c[0] for c in calls), statistics.median(c[1] for c in calls)


def wait_for_nodes(env, wanted: set[str]) -> None:
    deadline = time.monotonic() + 120
    while not wanted <= set(subprocess.run(
            [ROS2, 'node', 'list', '--no-daemon'], env=env, capture_output=True,
            text=True).stdout.split()):
        if time.monotonic() >= deadline:
            raise RuntimeError(f'{wanted} did not appear')


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--repeats', type=int, default=3, help='calls per figure (the median)')
    p.add_argument('--busy', type=int, default=2,
                   help='busy loops beside the last warm figures (default 2)')
    p.add_argument('--out', default=os.path.join(ROOT, 'results', 'bench.json'))
    p.add_argument('--doc', default=os.path.join(ROOT, performance_page.PAGE),
                   help="the page its table is added to ('' to leave it)")
    args = p.parse_args(argv)
    env = isolated_environment(dict(os.environ, ROS_DOMAIN_ID=str(
        os.environ.get('ROS_DOMAIN_ID') or 170 + os.getpid() % 30)))
    domain = int(env['ROS_DOMAIN_ID'])
    load_before = os.getloadavg()
    table, lines, busy_load = {}, [], []
    with tempfile.TemporaryDirectory() as logs, Launch(logs, env) as launch:
        launch.node('rl_env_node', 'env_node', namespace='/bench')
        launch.node('rl_agent_node', 'agent_node', namespace='/bench')
        try:
            wait_for_nodes(env, {'/bench/env_node', '/bench/agent_node'})
            for command in VERBS:
                cold = []
                for _ in range(args.repeats):
                    daemon.stop(domain)
                    cold.append(timed(env, *command))
                daemon.stop(domain)
                subprocess.run([ROS2, 'daemon', 'start'], env=env, check=True,
                               capture_output=True)
                time.sleep(MIN_WAIT + 1)   # older than --min-wait
                timed(env, *command)   # untimed: it waits until the daemon's graph settled
                warm = [timed(env, *command) for _ in range(args.repeats)]
                installed = [timed(env, *command, installed=True)
                             for _ in range(args.repeats)]
                loops = [launch.start(f'busy{i}', ['yes'], stdout=subprocess.DEVNULL)
                         for i in range(args.busy)]
                try:
                    busy = [timed(env, *command) for _ in range(args.repeats)]
                    busy_load.append(os.getloadavg()[0])
                finally:
                    for loop in loops:
                        loop.stop()
                        launch.processes.remove(loop)
                name = ' '.join(command)
                row = table[name] = {}
                for key, calls in (('cold', cold), ('warm', warm),
                                   ('warm_installed', installed), ('warm_busy', busy)):
                    row[f'{key}_s'], row[f'{key}_cpu_s'] = medians(calls)
                lines.append(
                    f'{name:32} cold {row["cold_s"]:5.2f} s   warm {row["warm_s"]:5.2f} s '
                    f'(CPU {row["warm_cpu_s"]:4.2f} s)   installed {row["warm_installed_s"]:5.2f}'
                    f' s (CPU {row["warm_installed_cpu_s"]:4.2f} s)   beside {args.busy} busy '
                    f'loops {row["warm_busy_s"]:5.2f} s')
                print(lines[-1], flush=True)
        finally:
            daemon.stop(domain)
    out = {}
    if os.path.exists(args.out):
        with open(args.out) as f:
            out = json.load(f)
    out['graph_verbs'] = {'seconds': table, 'repeats': args.repeats, 'busy_loops': args.busy,
                          'load_average': {'before': load_before, 'after': os.getloadavg(),
                                           'with_busy_loops': busy_load},
                          'nodes': ['/bench/env_node', '/bench/agent_node']}
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out + '.tmp', 'w') as f:
        json.dump(out, f, indent=1)
    os.replace(args.out + '.tmp', args.out)
    lines.append(f'load average before {load_before[0]:.1f}, after {os.getloadavg()[0]:.1f}; '
                 f'beside the busy loops {min(busy_load):.1f} to {max(busy_load):.1f}')
    print(lines[-1])
    if args.doc:
        performance_page.add_section('The list verbs, graph daemon cold and warm '
                                     '(bench/graph_verbs.py)', '\n'.join(lines), args.doc)
    return 0


if __name__ == '__main__':
    raise SystemExit(exit_on_stop('graph_verbs', main))
