"""How fast A3C learns slippery FrozenLake 4x4, by number of workers, against tabular
Q-learning, and what stale gradients cost.

    scripts/ros2 run rl_experiments a3c_study twin --workers 1 2 4 8 --seeds 5
    scripts/ros2 run rl_experiments a3c_study q_learning --seeds 5
    scripts/ros2 run rl_experiments a3c_study delay --workers 4 --delays 0 4 16 64 --seeds 5
    scripts/ros2 run rl_experiments a3c_study nodes --workers 1 2 4 8 --seeds 5
    scripts/ros2 run rl_experiments a3c_study learner_cost

Every run stops at the first evaluation whose greedy policy is worth --target exactly (the
probability of reaching the goal within the 100-step limit, by dynamic programming over the
lake's model). ``twin``: the synchronous A2C twin in one process
(``rl_experiments.a2c_in_process``); ``delay``: the same with each gradient applied only after
that many later ones (artificial staleness); ``q_learning``: the agent node's Q-learning in
one process (``run_in_process``, greedy value every 100 episodes); ``nodes``: the learner and
W workers as node processes (``rl_experiments.a3c_nodes``), wall-clock from the learner's first
update, with the speed-up over the first --workers value paired by seed (that seed's wall s at
the base W over its wall s at this W; median [min, max] over the seeds both reached) and the
machine's load average at the end of each run: a speed-up is shown only where its spread
excludes 1.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time

from rl_agent_node.a3c import A3CWorkerConfig
from rl_agent_node.q_learning import QLearningConfig
from rl_env_node.envs.frozen_lake import FrozenLakeConfig
from rl_experiments.a2c_in_process import LakeScore, train_a2c
from rl_experiments.in_process import run_in_process

LAKE = FrozenLakeConfig()


def spread(values, form: str = ',.0f') -> str:
    """median [min, max]"""
    if not values:
        return '-'
    return (f'{statistics.median(values):{form}} '
            f'[{min(values):{form}}, {max(values):{form}}]')


def speed_ups(base: dict[int, float], seconds: dict[int, float]) -> list[float]:
    """Per seed that reached the target in both: the base's wall s over these wall s."""
    return [base[seed] / seconds[seed] for seed in sorted(base.keys() & seconds.keys())
            if seconds[seed] > 0]


def table(header: list[str]) -> None:
    print('| ' + ' | '.join(header) + ' |')
    print('|' + '---|' * len(header), flush=True)


def row(cells) -> None:
    print('| ' + ' | '.join(str(c) for c in cells) + ' |', flush=True)


def twin_runs(args, config, workers: int, delay: int = 0):
    steps, seconds, staleness = [], [], []
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        start = time.perf_counter()
        run = train_a2c(LAKE, workers, config, seed, args.max_steps, args.eval_every,
                        args.target, delay=delay)
        elapsed = time.perf_counter() - start
        if args.verbose:
            print(f'  W={workers} delay={delay} seed={seed}: {run.steps_to_target} steps, '
                  f'{elapsed:.1f} s', flush=True)
        staleness.append(run.learner.staleness()['mean'])
        if run.steps_to_target is not None:
            steps.append(run.steps_to_target)
            seconds.append(elapsed)
    return steps, seconds, staleness


def study_twin(args, config) -> None:
    table(['workers', f'reached {args.target}', 'env steps: median [min, max]',
           'env steps per worker', 'wall s (one process)'])
    for workers in args.workers:
        steps, seconds, _ = twin_runs(args, config, workers)
        row([workers, f'{len(steps)}/{args.seeds}', spread(steps),
             spread([s / workers for s in steps]), spread(seconds, '.1f')])


def study_delay(args, config) -> None:
    workers = args.workers[0]
    table(['workers', 'delay (gradients)', 'mean staleness', f'reached {args.target}',
           'env steps: median [min, max]'])
    for delay in args.delays:
        steps, _, staleness = twin_runs(args, config, workers, delay)
        row([workers, delay, f'{statistics.mean(staleness):.1f}', f'{len(steps)}/{args.seeds}',
             spread(steps)])


def study_q_learning(args) -> None:
    config = QLearningConfig(**json.loads(args.q_config))
    table(['agent', f'reached {args.target}', 'env steps: median [min, max]',
           'episodes: median [min, max]', 'wall s'])
    steps, episodes, seconds = [], [], []
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        start = time.perf_counter()
        run = run_in_process(LAKE, seed, 'q_learning', config, seed + 1, args.max_episodes,
                             checkpoint_every=100,
                             until=lambda r: bool(r.checkpoints)
                             and r.checkpoints[-1][1] >= args.target)
        elapsed = time.perf_counter() - start
        hit = next((n for n, value in run.checkpoints if value >= args.target), None)
        if hit is not None:
            train_lengths = [n for n, e in zip(run.lengths, run.evaluation) if not e]
            steps.append(sum(train_lengths[:hit]))
            episodes.append(hit)
            seconds.append(elapsed)
    row([f'q_learning {json.dumps(config.as_dict())[:60]}...', f'{len(steps)}/{args.seeds}',
         spread(steps), spread(episodes), spread(seconds, '.1f')])


def nodes_run(workers: int, seed: int, target: float, timeout: float,
              learner_parameters: dict | None = None):
    """One run through node processes: (env steps, seconds from the first update, mean
    staleness) at the first parameters worth ``target``, or None. The env steps are the
    version reached times the learner's mean transitions per applied gradient."""
    from rl_experiments.a3c_nodes import LearnerWatch, read_learner, start_learner, \
        start_worker
    from rl_runtime.launching import Launch
    from rl_runtime.monitor import RunMonitor
    score = LakeScore(LAKE)
    first = reached = None
    with tempfile.TemporaryDirectory() as tmp:
        path = f'{tmp}/learner.npz'
        with Launch(tmp) as launch:
            monitor = RunMonitor(namespace='/a3c')
            watch = LearnerWatch(monitor)
            try:
                start_learner(launch, '/a3c', {'seed': seed, 'save_path': path,
                                               **(learner_parameters or {})})
                for w in range(workers):
                    start_worker(launch, '/a3c', w, seed=seed * 100 + w)
                checked = -1
                deadline = time.monotonic() + timeout
                while reached is None and time.monotonic() < deadline:
                    monitor.spin_once(0.05)
                    launch.check_alive()
                    if watch.params is None or watch.version == checked:
                        continue
                    checked = watch.version
                    if first is None and watch.version > 0:
                        first = time.monotonic()
                    if score(watch.greedy_policy()) >= target:
                        reached = time.monotonic()
            finally:
                monitor.destroy_node()
                launch.stop_all()
        learner = read_learner(path)
    if reached is None or learner is None or not learner.version:
        return None
    steps = round(checked * learner.transitions / learner.version)
    return steps, reached - first, learner.staleness()['mean']


def study_nodes(args) -> int:
    from rl_runtime.launching import launcher_main

    def body() -> int:
        base_workers, base = args.workers[0], None
        table(['workers (node pairs)', f'reached {args.target}', 'env steps: median [min, max]',
               'wall s from the first update', f'speed-up over W = {base_workers}, by seed',
               'mean staleness', 'load average (1 min)'])
        for workers in args.workers:
            steps, seconds, staleness, loads = [], {}, [], []
            for seed in range(args.first_seed, args.first_seed + args.seeds):
                result = nodes_run(workers, seed, args.target, args.timeout,
                                   json.loads(args.learner))
                loads.append(os.getloadavg()[0])
                if args.verbose:
                    print(f'  W={workers} seed={seed}: {result and result[:3]}', flush=True)
                if result is not None:
                    steps.append(result[0])
                    seconds[seed] = result[1]
                    staleness.append(result[2])
            if base is None:
                base = seconds
            row([workers, f'{len(steps)}/{args.seeds}', spread(steps),
                 spread(list(seconds.values()), '.1f'),
                 'base' if seconds is base else spread(speed_ups(base, seconds), '.2f'),
                 spread(staleness, '.1f'), spread(loads, '.1f')])
        return 0
    return launcher_main('a3c_study', body)


def study_learner_cost(args) -> None:
    """What one gradient costs the learner node's Python, without the DDS transport."""
    import numpy as np
    from rclpy.serialization import serialize_message
    from rl_agent_node.a3c import ActorCriticLearner
    from rl_agent_node.actor_critic import ActorCriticConfig, flatten
    from rl_msgs_py import a3c_codec
    learner = ActorCriticLearner(ActorCriticConfig(), 16, 4, 0)
    vector = np.random.default_rng(0).normal(size=80) * 0.01
    data = serialize_message(a3c_codec.encode_gradient(0, 5, 1, vector))
    n = 5000
    start = time.perf_counter()
    for _ in range(n):
        message = a3c_codec.decode_gradient(data)
        learner.apply_flat(learner.version, message.transitions, message.vector)
        arrays, version = learner.parameters()
        serialize_message(a3c_codec.encode_parameters(version, 1, flatten(arrays)))
    per = (time.perf_counter() - start) / n
    print(f'{per * 1e6:.0f} us per gradient (decode, checks, RMSProp step, parameters encoded '
          f'and serialized): at most {1 / per:,.0f} gradients/s on one core')


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='a3c_study', description=__doc__.split('\n\n')[0])
    parser.add_argument('study', choices=('twin', 'delay', 'q_learning', 'nodes',
                                          'learner_cost'))
    parser.add_argument('--workers', type=int, nargs='+', default=[1, 2, 4, 8])
    parser.add_argument('--delays', type=int, nargs='+', default=[0, 4, 16, 64])
    parser.add_argument('--seeds', type=int, default=5, help='seeds per setting')
    parser.add_argument('--first-seed', type=int, default=0)
    parser.add_argument('--target', type=float, default=0.70)
    parser.add_argument('--max-steps', type=int, default=300_000)
    parser.add_argument('--max-episodes', type=int, default=50_000, help='q_learning budget')
    parser.add_argument('--eval-every', type=int, default=1000, help='env steps')
    parser.add_argument('--timeout', type=float, default=600.0, help='nodes: s per run')
    parser.add_argument('--learner', default='{}',
                        help='nodes: JSON of a3c_learner parameters, e.g. {"publish_every": 8}')
    parser.add_argument('--config', default='{}',
                        help='JSON of A3CWorkerConfig overrides, e.g. {"n_steps": 10}')
    parser.add_argument('--q-config', default='{"epsilon_decay": 0.998}',
                        help='JSON of QLearningConfig overrides (default: the demo\'s decay)')
    parser.add_argument('--verbose', action='store_true', help='one line per run')
    args = parser.parse_args(argv)
    config = A3CWorkerConfig(**json.loads(args.config))
    if args.study in ('twin', 'delay'):
        print(f'a3c config: {json.dumps(config.as_dict())}', flush=True)
    if args.study == 'nodes':
        return study_nodes(args)
    {'twin': lambda: study_twin(args, config), 'delay': lambda: study_delay(args, config),
     'q_learning': lambda: study_q_learning(args),
     'learner_cost': lambda: study_learner_cost(args)}[args.study]()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
