"""``make bench``: the lock-step loop through ROS beside its floors, in one run, alternating.

1. in-process single-env loop: Gymnasium's FrozenLake and textbook scalar Q-learning, one step
   at a time (the fastest a single env goes without ROS);
2. in-process vector loop: the nodes' own env and agent servers over N envs, no ROS;
3. raw rclpy ping-pong between two processes with the lock-step's message pattern (a reward-
   and a state-sized message there, an action-sized one back): through rclpy's executor with
   message objects (what the one-env target compares with), and as serialized bytes through
   the nodes' hot path (the floor under the nodes);
4. env_node <-> agent_node: one env (the per-step breakdown from the nodes' own accounting of
   their hot-path work), N envs per batch for N in --sizes (the env's default lanes; where
   that is more than one, also with one lane, to show what the pipelining gives), two env
   nodes feeding one agent, N = 256 with and without the recorder (messages lost counted
   against the publishers' sequence numbers), and the viewer's cost at N = 256: one run with
   a Foxglove bridge in its namespace, alternating windows while a client process watches the
   state, reward and action channels and windows without it (each watched window over the
   unwatched one after it; the bridge's and the client's CPU; what the client received).
Figures are printed and written to results/bench.json (the best of the rounds, and the target
ratios round by round) and to docs/performance.md (the printed table with the command, commit
and load that produced it). Nothing is asserted.
"""
from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time

import gymnasium as gym
import numpy as np
import rclpy
from rclpy.signals import SignalHandlerOptions

from rl_agent_node.q_learning import QLearningConfig
from rl_core import rollout
from rl_env_node.env_server import default_lanes
from rl_env_node.envs.frozen_lake import FrozenLakeConfig
from rl_experiments.in_process import make_servers
from rl_runtime.launching import Launch, exit_on_stop
from rl_runtime.monitor import RunMonitor
from rl_runtime.run_launch import AGENT_STATUS, ENV_STATUS, RunDescription, start_run

HERE = os.path.dirname(os.path.abspath(__file__))
AGENT = {'epsilon_decay': 0.999, 'q_table_every': 0}
VIEWED = ('state', 'reward', 'action')    # what the viewer of the viewer-cost run watches


# --- in process ---------------------------------------------------------------------------

def in_process_single(seconds: float) -> float:
    """Gymnasium FrozenLake + scalar tabular Q-learning, a step at a time."""
    env = gym.make('FrozenLake-v1', is_slippery=True, max_episode_steps=100)
    q = np.zeros((16, 4))
    rng = np.random.default_rng(0)
    alpha, gamma, epsilon = 0.1, 0.99, 1.0
    steps, start = 0, time.perf_counter()
    state, _ = env.reset(seed=0)
    while time.perf_counter() - start < seconds:
        for _ in range(1000):
            if rng.random() < epsilon:
                action = int(rng.integers(4))
            else:
                row = q[state]
                best = np.flatnonzero(row == row.max())
                action = int(best[0] if best.size == 1 else rng.choice(best))
            nxt, reward, terminated, truncated, _ = env.step(action)
            target = reward + (0.0 if terminated else gamma * q[nxt].max())
            q[state, action] += alpha * (target - q[state, action])
            state = nxt
            steps += 1
            if terminated or truncated:
                epsilon = max(0.01, epsilon * 0.999)
                state, _ = env.reset()
    return steps / (time.perf_counter() - start)


def in_process_vector(num_envs: int, seconds: float) -> float:
    """One lane: in one thread nothing overlaps, and one batch per step is the fastest."""
    env, agent = make_servers(FrozenLakeConfig(), 0, 'q_learning',
                              QLearningConfig(epsilon_decay=AGENT['epsilon_decay']), 1, num_envs,
                              lanes=1)
    start = time.perf_counter()
    rollout.run(env, agent, lambda: time.perf_counter() - start >= seconds)
    return env.counters['steps'] / (time.perf_counter() - start)


# --- raw rclpy ------------------------------------------------------------------------------

def ping_pong(mode: str, seconds: float, rows: int = 1, pattern: str = 'lockstep') -> float:
    """Round trips/s, or NaN when the exchange does not complete."""
    opts = ['--mode', mode, '--pattern', pattern, '--rows', str(rows)]
    with Launch() as launch:
        launch.start('echo', [sys.executable, os.path.join(HERE, 'pingpong.py'), 'echo', *opts],
                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            out = subprocess.run([sys.executable, os.path.join(HERE, 'pingpong.py'), 'ping',
                                  '--seconds', str(seconds), *opts], env=launch.env,
                                 capture_output=True, text=True, timeout=seconds + 30)
        except subprocess.TimeoutExpired:
            return float('nan')
    lines = out.stdout.strip().splitlines()
    return json.loads(lines[-1]).get('round_trips_per_s', float('nan')) if lines else \
        float('nan')


# --- through the nodes ----------------------------------------------------------------------

def nodes(num_envs: int, seconds: float, env_nodes: int = 1, record: bool = False,
          lanes: int = 0) -> dict:
    """Steps/s of env node(s) <-> agent node, measured from the env's own counters
    (``lanes``: the env's parameter, 0 for its default)."""
    ns = f'/bench{os.getpid()}_{int(time.time() * 1000) % 100000}'
    log_dir = tempfile.mkdtemp(prefix='bench_')
    monitor = RunMonitor(namespace=ns, name='bench_monitor')
    recording = None
    try:
        with Launch(log_dir) as launch:
            if env_nodes == 1:
                if record:
                    from rl_bag.launch import Recording
                    recording = Recording(log_dir, name='bag', namespace=ns, ready_dir=log_dir)
                start_run(launch, monitor, RunDescription(
                    ns, {'num_envs': num_envs, 'lanes': lanes}, AGENT, recording=recording))
                env_monitors = [monitor]
            else:
                names = [f'env{i}' for i in range(env_nodes)]
                env_monitors = []
                for name in names:
                    launch.node('rl_env_node', 'env_node', f'env_node_{name}',
                                namespace=f'{ns}/{name}', parameters={'num_envs': num_envs})
                launch.node('rl_agent_node', 'agent_node', namespace=ns,
                            parameters=dict(AGENT, env_namespaces=names))
                env_monitors = [RunMonitor(namespace=f'{ns}/{n}', name=f'bench_{n}')
                                for n in names]

            def steps() -> int:
                return sum(m.counter(ENV_STATUS, 'steps') for m in env_monitors)

            def spin(duration: float, predicate=lambda: False) -> None:
                end = time.monotonic() + duration
                while time.monotonic() < end and not predicate():
                    for m in env_monitors + ([monitor] if monitor not in env_monitors else []):
                        m.spin_until(lambda: False, 0.02)
                    launch.check_alive()
            spin(60, lambda: steps() > 20 * num_envs)   # past discovery and warm-up
            s0, t0 = steps(), time.perf_counter()
            before = [dict(m.status(ENV_STATUS)) for m in env_monitors]
            agent_before = dict(monitor.status(AGENT_STATUS))
            spin(seconds)
            spin(1.2)      # the diagnostics after the window (they come every second)
            elapsed = time.perf_counter() - t0
            after = [m.status(ENV_STATUS) for m in env_monitors]
            agent_after = monitor.status(AGENT_STATUS)
            total = steps() - s0
    finally:
        for m in {id(x): x for x in [monitor] + (env_monitors if env_nodes > 1 else [])}.values():
            m.destroy_node()

    def delta(key, a=after, b=before):
        return sum(x.get(key, 0) - y.get(key, 0) for x, y in zip(a, b))
    batches = max(delta('stepped_batches'), 1)
    result = {'nodes_steps_per_s': total / elapsed, 'steps': delta('steps'),
              'lanes': lanes or default_lanes(num_envs),
              'republished': delta('republished'),
              'rows_per_message': delta('steps') / batches,
              'env_busy_us_per_batch': delta('hot_busy_us') / batches,
              'agent_busy_us_per_batch': (agent_after.get('hot_busy_us', 0)
                                          - agent_before.get('hot_busy_us', 0)) / batches}
    if recording is not None:
        result['messages_lost'] = messages_lost(recording.bag_dir)
    return result


def free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def cpu_seconds(pid: int) -> float:
    """User + system CPU time a process has used so far."""
    with open(f'/proc/{pid}/stat') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def viewer_cost(num_envs: int, seconds: float, pairs: int) -> dict:
    """One run of env node <-> agent node with a Foxglove bridge in its namespace; ``pairs``
    pairs of windows of ``seconds``, one while a client process (as the Foxglove app would
    be) watches the state, reward and action channels, one without it, in the order watched,
    not, not, watched, ... (a drift of the host's load over a pair of pairs cancels out).
    Steps/s of each window from the env's counters, the CPU the env and agent nodes used per
    step, the CPU the bridge and the client used a second while watched (and the bridge's
    when not), the messages a second the client received on each topic, and the host's load
    average at the start of each window."""
    ns = f'/view{os.getpid()}_{int(time.time() * 1000) % 100000}'
    log_dir = tempfile.mkdtemp(prefix='bench_view_')
    monitor = RunMonitor(namespace=ns, name='bench_view_monitor')
    port = free_port()
    watched, alone, bridge_cpu, client_cpu, idle_cpu, received = [], [], [], [], [], []
    loads = []   # the 1-minute load average at the start of each pair
    run_cpu = {'watched': [], 'not_watched': []}    # env + agent CPU seconds per step
    try:
        with Launch(log_dir) as launch:
            start_run(launch, monitor, RunDescription(ns, {'num_envs': num_envs}, AGENT))
            run_nodes = list(launch.processes)      # the env and agent nodes
            bridge = launch.node('rl_viz', 'foxglove_bridge', namespace=ns,
                                 parameters={'port': port})

            def run_cpu_seconds() -> float:
                return sum(cpu_seconds(p.pid) for p in run_nodes)

            def spin(duration: float, predicate=lambda: False) -> None:
                end = time.monotonic() + duration
                while time.monotonic() < end and not predicate():
                    monitor.spin_until(lambda: False, 0.02)
                    launch.check_alive()

            def window(kind: str) -> float:
                s0, t0 = monitor.counter(ENV_STATUS, 'steps'), time.perf_counter()
                c0 = run_cpu_seconds()
                spin(seconds)
                spin(1.2)      # the diagnostics after the window (they come every second)
                steps = monitor.counter(ENV_STATUS, 'steps') - s0
                run_cpu[kind].append((run_cpu_seconds() - c0) / max(steps, 1))
                return steps / (time.perf_counter() - t0)
            spin(60, lambda: monitor.counter(ENV_STATUS, 'steps') > 20 * num_envs)
            def watched_window(k: int) -> None:
                # Stopped after its window (SIGINT, or SIGTERM if it is slow to close).
                client = launch.start(f'viewer{k}', [
                    sys.executable, '-m', 'rl_viz.ws_client', *VIEWED, '--port', str(port),
                    '--seconds', str(3 * seconds + 60)],
                    may_end=(-signal.SIGINT, -signal.SIGTERM))
                spin(60, lambda: 'watching' in client.log())
                if 'watching' not in client.log():
                    raise RuntimeError(f'the viewer never received its topics:\n'
                                       f'{client.log()}')
                b0, c0, t0 = cpu_seconds(bridge.pid), cpu_seconds(client.pid), time.monotonic()
                watched.append(window('watched'))
                elapsed = time.monotonic() - t0
                bridge_cpu.append((cpu_seconds(bridge.pid) - b0) / elapsed)
                client_cpu.append((cpu_seconds(client.pid) - c0) / elapsed)
                rates = [json.loads(line)['messages_per_s'] for line in
                         client.log().splitlines() if line.startswith('{')]
                received.append({t.rsplit('/', 1)[-1]: r for t, r in rates[-1].items()}
                                if rates else {})
                client.stop()
                spin(1.0)   # the bridge sees the client go and unsubscribes

            def unwatched_window() -> None:
                b0, t0 = cpu_seconds(bridge.pid), time.monotonic()
                alone.append(window('not_watched'))
                idle_cpu.append((cpu_seconds(bridge.pid) - b0) / (time.monotonic() - t0))
            for k in range(pairs):
                loads.append(os.getloadavg()[0])
                if k % 2 == 0:
                    watched_window(k)
                    unwatched_window()
                else:
                    unwatched_window()
                    watched_window(k)
    finally:
        monitor.destroy_node()
    return {'watched_steps_per_s': watched, 'not_watched_steps_per_s': alone,
            'bridge_cpu_per_s': bridge_cpu, 'client_cpu_per_s': client_cpu,
            'idle_bridge_cpu_per_s': idle_cpu, 'viewer_messages_per_s': received,
            'run_cpu_us_per_step_watched': [1e6 * v for v in run_cpu['watched']],
            'run_cpu_us_per_step_not_watched': [1e6 * v for v in run_cpu['not_watched']],
            'load_average': loads}


def messages_lost(bag_dir: str) -> int | None:
    """Stream messages missing from the bag, by the recorder's count of the publishers'
    sequence numbers (gaps, and a first number other than 1)."""
    from rl_bag.reader import Bag
    from rl_bag.metadata import RECORDER_STATS_RECORD
    try:
        bag = Bag(bag_dir)
        for _ in bag.messages(topics=()):   # the metadata records are read with the files
            pass
        records = [data for name, data in bag.metadata_records()
                   if name == RECORDER_STATS_RECORD]
        stats = json.loads(records[-1]['topics'])
    except Exception as exc:   # noqa: BLE001 - a figure, not a test: say unknown, and why
        print(f'messages lost: unknown ({type(exc).__name__}: {exc})', file=sys.stderr)
        return None
    lost = 0
    for name, s in stats.items():
        if name.rsplit('/', 1)[-1] in ('state', 'reward', 'action') and s['first_sequence']:
            lost += s['sequence_gaps'] + s['first_sequence'] - 1
    return lost


# --- the run ----------------------------------------------------------------------------------

def best(values):
    finite = [v for v in values if v == v]
    return max(finite) if finite else float('nan')


def steps_per_s(run) -> float:
    return run['nodes_steps_per_s'] if isinstance(run, dict) else run


def round_ratios(numerators: list, denominators: list) -> list[float]:
    """Each round's figure over the same round's figure of the other kind. Both come from one
    round, so a change in the host's load from one round to the next cancels out (best
    against best pairs figures from different rounds)."""
    return [steps_per_s(a) / steps_per_s(b) for a, b in zip(numerators, denominators)]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--seconds', type=float, default=8.0, help='length of each measurement')
    p.add_argument('--repeats', type=int, default=3, help='alternating rounds; best is kept')
    p.add_argument('--sizes', default='1,16,64,256,1024,4096',
                   help='envs per batch to measure through the nodes')
    p.add_argument('--viewer-pairs', type=int, default=8,
                   help='windows with and without a viewer, alternating, per round')
    p.add_argument('--viewer-only', action='store_true',
                   help="only the viewer's cost: --repeats runs of --viewer-pairs pairs, "
                        'merged into --out under "viewer"; the page is left as it is')
    p.add_argument('--quick', action='store_true',
                   help='one round of short measurements (about 3 minutes)')
    p.add_argument('--out', default=os.path.join('results', 'bench.json'))
    p.add_argument('--doc', default=os.path.join('docs', 'performance.md'),
                   help="the page that shows the current figures ('' to leave it)")
    args = p.parse_args(argv)
    if args.quick:
        args.seconds, args.repeats = 3.0, 1
        args.sizes = '1,16,256,4096'
    sizes = [int(s) for s in args.sizes.split(',')]
    os.environ.setdefault('ROS_DOMAIN_ID', str(200 + os.getpid() % 30))
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    if args.viewer_only:
        try:
            return viewer_only(args)
        finally:
            rclpy.try_shutdown()
    load_before = os.getloadavg()
    rounds: dict[str, list] = {}

    def add(key, value):
        rounds.setdefault(key, []).append(value)
    try:
        for r in range(args.repeats):   # alternate, so background load hits all alike
            print(f'round {r + 1}/{args.repeats} ...', file=sys.stderr, flush=True)
            add('in_process', in_process_single(args.seconds / 2))
            add('ping_pong_2to1', ping_pong('executor', args.seconds))
            add('ping_pong_2to1_raw', ping_pong('raw', args.seconds))
            for n in sizes:
                add(f'in_process_vector_{n}', in_process_vector(n, args.seconds / 2))
                add(f'nodes_{n}', nodes(n, args.seconds))
                if default_lanes(n) > 1:
                    add(f'nodes_{n}_one_lane', nodes(n, args.seconds, lanes=1))
            add('env_nodes_2', nodes(sizes[len(sizes) // 2], args.seconds, env_nodes=2))
            add('recorder_on', nodes(256, args.seconds, record=True))
            add('recorder_off', nodes(256, args.seconds))
            add('viewer', viewer_cost(256, args.seconds, args.viewer_pairs))
            if r == 0:
                add('ping_pong_events', ping_pong('events', min(args.seconds, 3.0)))
    finally:
        rclpy.try_shutdown()

    def best_run(key):
        return max(rounds[key], key=steps_per_s)
    one = best_run('nodes_1')
    rt_raw = best(rounds['ping_pong_2to1_raw'])
    breakdown = {'round_trip_raw_us': 1e6 / rt_raw if rt_raw == rt_raw else None,
                 'env_node_us': one['env_busy_us_per_batch'],
                 'agent_node_us': one['agent_busy_us_per_batch'],
                 'step_us': 1e6 / one['nodes_steps_per_s']}
    out = {
        'in_process_steps_per_s': best(rounds['in_process']),
        'ping_pong_2to1_rt_per_s': best(rounds['ping_pong_2to1']),
        'ping_pong_2to1_raw_rt_per_s': rt_raw,
        'ping_pong_events_rt_per_s': best(rounds['ping_pong_events']),
        'lockstep_steps_per_s': one['nodes_steps_per_s'],
        'lockstep_breakdown_us': breakdown,
        'batched': {str(n): dict(best_run(f'nodes_{n}'), in_process_vector_steps_per_s=best(
            rounds[f'in_process_vector_{n}'])) for n in sizes},
        'one_lane': {str(n): best_run(f'nodes_{n}_one_lane') for n in sizes
                     if f'nodes_{n}_one_lane' in rounds},
        'env_nodes_2': dict(best_run('env_nodes_2'), N=sizes[len(sizes) // 2]),
        'recorder': {'N': 256,
                     'nodes_steps_per_s_recording': best_run('recorder_on')['nodes_steps_per_s'],
                     'nodes_steps_per_s_not_recording':
                         best_run('recorder_off')['nodes_steps_per_s'],
                     'messages_lost': best_run('recorder_on').get('messages_lost')},
        'viewer': viewer_summary(rounds['viewer']),
        'round_by_round': {
            'nodes_over_in_process_vector': {
                str(n): round_ratios(rounds[f'nodes_{n}'], rounds[f'in_process_vector_{n}'])
                for n in sizes},
            'nodes_over_in_process_single': {
                str(n): round_ratios(rounds[f'nodes_{n}'], rounds['in_process']) for n in sizes},
            'recording_over_not_recording': round_ratios(rounds['recorder_on'],
                                                         rounds['recorder_off'])},
        'load_average': {'before': load_before, 'after': os.getloadavg()},
        'settings': {'seconds': args.seconds, 'repeats': args.repeats, 'sizes': sizes},
        'all_rounds': rounds,
    }
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, 'w') as f:
        json.dump(out, f, indent=1, default=float)
    table = io.StringIO()
    with contextlib.redirect_stdout(table):
        print_table(out)
    print(table.getvalue(), end='')
    if args.doc:
        write_doc(args.doc, table.getvalue(), argv if argv is not None else sys.argv[1:])
    return 0


def viewer_only(args) -> int:
    runs = []
    for r in range(args.repeats):
        print(f'viewer run {r + 1}/{args.repeats} ...', file=sys.stderr, flush=True)
        runs.append(viewer_cost(256, args.seconds, args.viewer_pairs))
    view = viewer_summary(runs)
    print_viewer(view)
    out = {}
    if os.path.exists(args.out):
        with open(args.out) as f:
            out = json.load(f)
    out['viewer'] = dict(view, settings={'seconds': args.seconds, 'runs': args.repeats,
                                         'pairs': args.viewer_pairs}, all_runs=runs)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, 'w') as f:
        json.dump(out, f, indent=1, default=float)
    return 0


def viewer_summary(runs: list[dict]) -> dict:
    """The viewer's cost: each watched window over the unwatched one right after it (the
    pairs of all rounds), their median, and the CPU and messages while watched."""
    ratios = [w / a for run in runs for w, a in zip(run['watched_steps_per_s'],
                                                    run['not_watched_steps_per_s'])]

    def all_of(key):
        return [v for run in runs for v in run[key]]
    received = all_of('viewer_messages_per_s')
    costs = [100 * (1 - r) for r in ratios]
    # The CPU the viewing adds (the bridge's over its idle CPU, and the client's) over the
    # CPU the env and agent nodes use a second: what a viewer takes from a run that is short
    # of CPU, and a figure the host's other load moves far less than steps/s.
    run_cpu_per_s = np.median([us * 1e-6 * rate for run in runs for us, rate in zip(
        run['run_cpu_us_per_step_watched'], run['watched_steps_per_s'])])
    added = [b - i + c for run in runs for b, i, c in zip(
        run['bridge_cpu_per_s'], run['idle_bridge_cpu_per_s'], run['client_cpu_per_s'])]
    return {'N': 256, 'topics': list(VIEWED), 'watched_over_not_watched': ratios,
            'median_ratio': float(np.median(ratios)),
            'cost_percent': {'median': float(np.median(costs)),
                             'quartiles': [float(q) for q in np.percentile(costs, [25, 75])],
                             'pairs': len(costs)},
            'viewer_cpu_over_run_cpu': float(np.median(added) / run_cpu_per_s),
            'run_cpu_per_s': float(run_cpu_per_s),
            'load_average': {'min': min(all_of('load_average')),
                             'max': max(all_of('load_average'))},
            'watched_steps_per_s': all_of('watched_steps_per_s'),
            'not_watched_steps_per_s': all_of('not_watched_steps_per_s'),
            'bridge_cpu_per_s': float(np.median(all_of('bridge_cpu_per_s'))),
            'client_cpu_per_s': float(np.median(all_of('client_cpu_per_s'))),
            'idle_bridge_cpu_per_s': float(np.median(all_of('idle_bridge_cpu_per_s'))),
            'run_cpu_us_per_step_watched': float(np.median(all_of(
                'run_cpu_us_per_step_watched'))),
            'run_cpu_us_per_step_not_watched': float(np.median(all_of(
                'run_cpu_us_per_step_not_watched'))),
            'viewer_messages_per_s': {t: float(np.median([r.get(t, 0.0) for r in received]))
                                      for t in VIEWED}}


def write_doc(path: str, table: str, argv: list[str]) -> None:
    """docs/performance.md: this run's table, with what produced it; never edited by hand."""
    commit = subprocess.run(['git', 'rev-parse', '--short', 'HEAD'], capture_output=True,
                            text=True).stdout.strip() or 'unknown'
    command = ' '.join(['make bench', *(['ARGS="' + ' '.join(argv) + '"'] if argv else [])])
    text = (
        '# Performance\n\n'
        f'Written by `{command}` (`bench/lockstep.py`) at commit `{commit}` on '
        f'{time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}, on a {os.cpu_count()}-core '
        'machine; the load averages are in the last line. What each figure measures is in '
        "`bench/lockstep.py`'s docstring; the raw rounds are in `results/bench.json`. Figures "
        'on a shared machine swing with its load: compare figures of one run.\n\n'
        f'```\n{table}```\n')
    with open(path, 'w', encoding='utf-8') as f:
        f.write(text)


def print_viewer(view: dict) -> None:
    cost = view['cost_percent']
    print(f'N = 256 watched in Foxglove ({", ".join(view["topics"])}): cost {cost["median"]:.1f} '
          f'% of steps/s (median; quartiles {cost["quartiles"][0]:.1f} to '
          f'{cost["quartiles"][1]:.1f} %) over {cost["pairs"]} pairs of windows (watched and '
          f'not, alternating), load average {view["load_average"]["min"]:.1f} to '
          f'{view["load_average"]["max"]:.1f}; bridge CPU {100 * view["bridge_cpu_per_s"]:.1f} '
          f'% of a core watched ({100 * view["idle_bridge_cpu_per_s"]:.1f} % not), client '
          f'{100 * view["client_cpu_per_s"]:.1f} %; the client received '
          + ', '.join(f'{t} {r:.0f}' for t, r in view['viewer_messages_per_s'].items())
          + ' messages/s')
    print(f'  env + agent CPU per step: {view["run_cpu_us_per_step_watched"]:.2f} us watched, '
          f'{view["run_cpu_us_per_step_not_watched"]:.2f} us not (medians); the viewing '
          f'(bridge over idle, and client) used {100 * view["viewer_cpu_over_run_cpu"]:.1f} % '
          f'of the CPU the env and agent used ({view["run_cpu_per_s"]:.2f} cores)')


def print_table(out: dict) -> None:
    single = out['in_process_steps_per_s']
    pp, raw = out['ping_pong_2to1_rt_per_s'], out['ping_pong_2to1_raw_rt_per_s']
    lock = out['lockstep_steps_per_s']
    b = out['lockstep_breakdown_us']
    print(f'in-process single-env Gymnasium + Q-learning   {single:10.0f} steps/s')
    print(f'raw rclpy ping-pong 2+1, executor + messages   {pp:10.0f} round trips/s')
    print(f'raw rclpy ping-pong 2+1, bytes on the hot path {raw:10.0f} round trips/s')
    events = out['ping_pong_events_rt_per_s']
    print('raw rclpy ping-pong, EventsExecutor            ' + (
        f'{events:10.0f} round trips/s' if events == events else
        '   did not complete the exchange'))
    print(f'lock-step env_node <-> agent_node, 1 env       {lock:10.0f} steps/s  '
          f'({lock / pp:.2f} x executor ping-pong, {lock / raw:.2f} x hot-path ping-pong; '
          f'target >= 0.90 x executor ping-pong)')
    print(f'  per step: {b["step_us"]:.0f} us = hot-path round trip {b["round_trip_raw_us"]:.0f}'
          f' us + env node {b["env_node_us"]:.0f} us + agent node {b["agent_node_us"]:.0f} us '
          f'+ the rest')
    print(f'{"N":>6} {"lanes":>5} {"nodes steps/s":>14} {"in-process vector":>18} '
          f'{"nodes/vector":>13} {"nodes/single":>13} {"rows/msg":>9} {"republished":>12}')
    for n, r in out['batched'].items():
        vec = r['in_process_vector_steps_per_s']
        print(f'{n:>6} {r["lanes"]:5d} {r["nodes_steps_per_s"]:14.0f} {vec:18.0f} '
              f'{r["nodes_steps_per_s"] / vec:13.2f} {r["nodes_steps_per_s"] / single:13.2f} '
              f'{r["rows_per_message"]:9.1f} {r["republished"]:12d}')
    for n, r in out['one_lane'].items():
        lanes = out['batched'][n]
        print(f'N = {n} with one lane: {r["nodes_steps_per_s"]:.0f} steps/s '
              f'({lanes["lanes"]} lanes: {lanes["nodes_steps_per_s"] / r["nodes_steps_per_s"]:.2f}'
              f' x that)')
    e2 = out['env_nodes_2']
    print(f'two env nodes x {e2["N"]} envs, one agent: {e2["nodes_steps_per_s"]:.0f} steps/s')
    rec = out['recorder']
    on, off = rec['nodes_steps_per_s_recording'], rec['nodes_steps_per_s_not_recording']
    print(f'N = 256 recording every topic: {on:.0f} steps/s vs {off:.0f} not recording '
          f'({100 * (1 - on / off):.1f} % cost), messages lost: {rec["messages_lost"]}')
    print_viewer(out['viewer'])
    by_round = out['round_by_round']

    def listed(values, digits=2):
        return ' '.join(f'{v:.{digits}f}' for v in values)
    print('round by round (each figure over its own round\'s):')
    for n, values in by_round['nodes_over_in_process_vector'].items():
        print(f'  N = {n:>4}: nodes/vector {listed(values)}, nodes/single '
              f'{listed(by_round["nodes_over_in_process_single"][n])}')
    print(f'  recording cost at N = 256: '
          f'{listed([100 * (1 - v) for v in by_round["recording_over_not_recording"]], 1)} %')
    print(f'  viewer cost at N = 256, pair by pair: '
          f'{listed([100 * (1 - v) for v in out["viewer"]["watched_over_not_watched"]], 1)} %')
    print(f'load average before {out["load_average"]["before"]}, after '
          f'{out["load_average"]["after"]}')


if __name__ == '__main__':
    raise SystemExit(exit_on_stop('lockstep', main))
