"""The lock-step loop in one process: what an env node and an agent node do, without ROS.

The env side (``rl_env_node.env_server.EnvServer``) and the agent side
(``rl_agent_node.agent_server.StreamServer``) are the very classes the two nodes wrap; here
their outputs are handed over directly instead of being published. Messages reach the agent in
the order the env node publishes them (reward, then state), so a seeded run here is the same
run as through the nodes, step for step, only faster.

    env = EnvServer(vector_env, seed, run_id)
    agent = StreamServer(AgentCore(algorithm, ...), num_envs, run_id=run_id)
    rollout.run(env, agent, until=lambda: agent.core.train_episodes_done >= 1000)
"""
from __future__ import annotations

from typing import Callable


class Stalled(RuntimeError):
    """The agent answered nothing the env could step: in one process nothing else would."""


def run(env, agent, until: Callable[[], bool], on_stats: Callable | None = None,
        on_step: Callable | None = None) -> int:
    """Steps until ``until()`` (checked after every batch step); ``on_stats(rows)`` gets every
    batch of finished-episode statistics, ``on_step(output)`` every env output. Returns the
    number of batch steps."""
    output = env.start()
    steps = 0
    while True:
        if on_step is not None:
            on_step(output)
        answers = agent.on_reward(output.reward) if output.reward is not None else []
        answers += agent.on_state(output.state)
        actions = None
        for answer, stats in answers:
            if stats is not None and on_stats is not None:
                on_stats(stats)
            if answer is not None:
                if actions is not None:
                    raise Stalled('the agent answered one batch with two messages')
                actions = answer
        steps += 1
        if until():
            return steps
        if actions is None:
            raise Stalled(f'no action after batch step {steps}')
        output = env.on_action(actions)
        if output is None:
            raise Stalled(f'the env stepped nothing after batch step {steps}: '
                          f'{env.counters}')
