"""``make bench`` (second part): the Gymnasium API over ROS beside the same env in process.

CartPole-v1 stepped with random actions (drawn before the clock starts), N envs per step:

1. through an env node and ``RosVectorEnv`` (``gym.make_vec('rl_ros2/RosEnv-v0')``): the env
   node serves CartPole through its vector entry point;
2. in process, ``gym.make_vec('CartPole-v1', vectorization_mode='sync')`` (``SyncVectorEnv``);
3. in process, ``gym.make_vec('CartPole-v1', vectorization_mode='vector_entry_point')``;

for N in --sizes, the three in turn, round after round (background load hits all alike); and
with one env, the client's lock-step step beside the agent node's (``bench/lockstep.py``'s
env_node <-> agent_node run, FrozenLake: the env the agent node serves) and the client on the
same FrozenLake env node. Figures are env steps per second; the ratios are taken round by round.
Printed, and written into results/bench.json under ``gym_client`` (the rest of the file is
left as ``bench/lockstep.py`` wrote it). Nothing is asserted.
"""
from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import sys
import tempfile
import time

import gymnasium as gym
import numpy as np
import rclpy
from rclpy.signals import SignalHandlerOptions

import rl_gym  # noqa: F401 - registers rl_ros2/RosEnv-v0
from rl_runtime.launching import Launch, exit_on_stop

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import lockstep  # noqa: E402 - bench/lockstep.py: the agent node's lock-step run
import performance_page  # noqa: E402

BLOCK = 1000    # random actions drawn ahead, reused cyclically


def step_rate(envs, num_envs: int, n_actions: int, seconds: float) -> float:
    """Env steps per second of ``envs`` under random actions, after a short warm-up."""
    actions = np.random.default_rng(0).integers(n_actions, size=(BLOCK, num_envs))
    envs.reset(seed=0)
    for a in actions[:20]:
        envs.step(a)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for a in actions[:100]:
            envs.step(a)
        steps += 100
    return steps * num_envs / (time.perf_counter() - start)


def in_process(mode: str, num_envs: int, seconds: float) -> float:
    envs = gym.make_vec('CartPole-v1', num_envs=num_envs, vectorization_mode=mode)
    try:
        return step_rate(envs, num_envs, 2, seconds)
    finally:
        envs.close()


def through_ros(env_id: str, num_envs: int, seconds: float) -> float:
    ns = f'/gymbench{os.getpid()}_{int(time.time() * 1000) % 100000}'
    with Launch(tempfile.mkdtemp(prefix='gym_bench_')) as launch:
        launch.node('rl_env_node', 'env_node', namespace=ns,
                    parameters={'env_id': env_id, 'num_envs': num_envs})
        envs = gym.make_vec('rl_ros2/RosEnv-v0', num_envs=num_envs, namespace=ns,
                            timeout=60.0)
        try:
            return step_rate(envs, num_envs, envs.single_action_space.n, seconds)
        finally:
            envs.close()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--seconds', type=float, default=5.0, help='length of each measurement')
    p.add_argument('--repeats', type=int, default=3, help='alternating rounds; best is kept')
    p.add_argument('--sizes', default='1,64,256', help='envs per step')
    p.add_argument('--quick', action='store_true', help='one round of 2-second measurements')
    p.add_argument('--out', default=os.path.join('results', 'bench.json'))
    p.add_argument('--doc', default=performance_page.PAGE,
                   help="the page its table is added to ('' to leave it)")
    args = p.parse_args(argv)
    if args.quick:
        args.seconds, args.repeats = 2.0, 1
    sizes = [int(s) for s in args.sizes.split(',')]
    os.environ.setdefault('ROS_DOMAIN_ID', str(200 + os.getpid() % 30))
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)   # the agent node's run
    load_before = os.getloadavg()
    rounds: dict[str, list] = {}

    def add(key, value):
        rounds.setdefault(key, []).append(value)
    try:
        for r in range(args.repeats):
            print(f'gym client round {r + 1}/{args.repeats} ...', file=sys.stderr, flush=True)
            for n in sizes:
                add(f'ros_{n}', through_ros('CartPole-v1', n, args.seconds))
                add(f'sync_{n}', in_process('sync', n, args.seconds))
                add(f'vector_entry_point_{n}', in_process('vector_entry_point', n,
                                                          args.seconds))
            add('client_frozenlake_1', through_ros('FrozenLake-v1', 1, args.seconds))
            add('agent_node_frozenlake_1',
                lockstep.nodes(1, args.seconds)['nodes_steps_per_s'])
    finally:
        rclpy.try_shutdown()

    def ratios(a: str, b: str) -> list[float]:
        return [x / y for x, y in zip(rounds[a], rounds[b])]
    out = {
        'env_steps_per_s': {key: max(values) for key, values in rounds.items()},
        'round_by_round': {
            **{f'ros_over_sync_{n}': ratios(f'ros_{n}', f'sync_{n}') for n in sizes},
            **{f'ros_over_vector_entry_point_{n}': ratios(f'ros_{n}', f'vector_entry_point_{n}')
               for n in sizes},
            # Step time ratio: the agent node's rate over the client's (> 1: the client's
            # step takes longer).
            'client_step_over_agent_node_step_1': ratios('agent_node_frozenlake_1',
                                                         'client_frozenlake_1')},
        'load_average': {'before': load_before, 'after': os.getloadavg()},
        'settings': {'seconds': args.seconds, 'repeats': args.repeats, 'sizes': sizes},
        'all_rounds': rounds,
    }
    results = {}
    if os.path.exists(args.out):
        with open(args.out, encoding='utf-8') as f:
            results = json.load(f)
    results['gym_client'] = out
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, 'w', encoding='utf-8') as f:
        json.dump(results, f, indent=1, default=float)
    table = io.StringIO()
    with contextlib.redirect_stdout(table):
        print_table(out, sizes)
    print(table.getvalue(), end='')
    if args.doc:
        performance_page.add_section('The Gymnasium client (bench/gym_client.py)',
                                     table.getvalue(), args.doc)
    return 0


def print_table(out: dict, sizes: list[int]) -> None:
    best, by_round = out['env_steps_per_s'], out['round_by_round']

    def listed(values):
        return ' '.join(f'{v:.2f}' for v in values)
    print('CartPole-v1, random actions, env steps/s (best round):')
    print(f'{"N":>6} {"env node + RosVectorEnv":>24} {"SyncVectorEnv":>14} '
          f'{"vector entry point":>19} {"ros/sync":>9} {"ros/vector":>11}')
    for n in sizes:
        ros, sync, vec = best[f'ros_{n}'], best[f'sync_{n}'], best[f'vector_entry_point_{n}']
        print(f'{n:>6} {ros:24.0f} {sync:14.0f} {vec:19.0f} {ros / sync:9.2f} {ros / vec:11.3f}')
    print('round by round: ' + '; '.join(
        f'N = {n}: ros/sync {listed(by_round[f"ros_over_sync_{n}"])}, ros/vector '
        f'{listed(by_round[f"ros_over_vector_entry_point_{n}"])}' for n in sizes))
    client, agent = best['client_frozenlake_1'], best['agent_node_frozenlake_1']
    print(f'one env (FrozenLake): client step {1e6 / client:.0f} us, agent node lock-step '
          f'step {1e6 / agent:.0f} us; client/agent node step time round by round '
          f'{listed(by_round["client_step_over_agent_node_step_1"])}')
    print(f'load average before {out["load_average"]["before"]}, after '
          f'{out["load_average"]["after"]}')


if __name__ == '__main__':
    raise SystemExit(exit_on_stop('gym_client', main))
