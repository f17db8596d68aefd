"""The node path's own work per batch step, in one process: what env_node and agent_node do
for one step (decode, server, algorithm, encode) without DDS between them.

    scripts/ros_env.sh python bench/step_cost.py --envs 1 --steps 20000      # CPU time per step
    scripts/ros_env.sh valgrind --tool=callgrind --trace-children=yes \\
        $(which python) bench/step_cost.py --envs 1 --steps 300            # instructions

CPU time swings with the machine's load; callgrind's instruction count does not (run it with
--steps 0 too and subtract: the difference divided by the steps is the count per step).
"""
from __future__ import annotations

import argparse
import time

from rl_agent_node.q_learning import QLearningConfig
from rl_env_node.envs.frozen_lake import FrozenLakeConfig
from rl_experiments.in_process import make_servers
from rl_msgs_py import codec


def run(steps: int, envs: int) -> float:
    env, agent = make_servers(FrozenLakeConfig(), 0, 'q_learning', QLearningConfig(), 1, envs)
    out, = env.start()
    start = time.process_time()
    for _ in range(steps):
        answers = []
        if out.reward is not None:
            answers += agent.on_reward(codec.decode_reward(
                codec.encode_reward_raw(out.reward), max_rows=envs))
        answers += agent.on_state(codec.decode_state(
            codec.encode_state_raw(out.state), max_rows=2 * envs))
        action = next(a for a, _ in answers if a is not None)
        out, = env.on_action(codec.decode_action(codec.encode_action_raw(action), max_rows=envs))
    return (time.process_time() - start) / max(steps, 1)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--envs', type=int, default=1)
    p.add_argument('--steps', type=int, default=20000)
    args = p.parse_args()
    seconds = run(args.steps, args.envs)
    if args.steps:
        print(f'{args.envs} envs: {seconds * 1e6:.1f} us of CPU per batch step '
              f'({seconds * 1e6 / args.envs:.2f} us per env step)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
