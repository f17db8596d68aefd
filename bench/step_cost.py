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


def run(steps: int, envs: int) -> tuple[float, float, float]:
    """CPU seconds per batch step: (total, env side, agent side). The agent side is what
    agent_node does per batch (decode reward and state, the server, encode the action), the
    env side the rest (decode the action, step, encode reward and state)."""
    env, agent = make_servers(FrozenLakeConfig(), 0, 'q_learning', QLearningConfig(), 1, envs,
                              lanes=1)
    out, = env.start()
    clock = time.process_time
    agent_side = 0.0
    start = clock()
    for _ in range(steps):
        reward = None if out.reward is None else codec.encode_reward_raw(out.reward)
        state = codec.encode_state_raw(out.state)
        t0 = clock()
        answers = []
        if reward is not None:
            answers += agent.on_reward(codec.decode_reward(reward, max_rows=envs))
        answers += agent.on_state(codec.decode_state(state, max_rows=2 * envs))
        action = codec.encode_action_raw(next(a for a, _ in answers if a is not None))
        agent_side += clock() - t0
        out, = env.on_action(codec.decode_action(action, max_rows=envs))
    total = (clock() - start) / max(steps, 1)
    agent_side /= max(steps, 1)
    return total, total - agent_side, agent_side


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--envs', type=int, default=1)
    p.add_argument('--steps', type=int, default=20000)
    args = p.parse_args()
    seconds, env_side, agent_side = run(args.steps, args.envs)
    if args.steps:
        print(f'{args.envs} envs: {seconds * 1e6:.1f} us of CPU per batch step '
              f'({seconds * 1e6 / args.envs:.2f} us per env step; env side '
              f'{env_side * 1e6:.1f} us, agent side {agent_side * 1e6:.1f} us)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
