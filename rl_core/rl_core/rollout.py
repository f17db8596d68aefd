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


class Lockstep:
    """One env server and one agent stream server handing their outputs to each other, one
    batch step per :meth:`step`: what :func:`run` loops over, and what several pairs stepped in
    turn (the synchronous A2C twin) share."""

    def __init__(self, env, agent, on_stats: Callable | None = None,
                 on_step: Callable | None = None):
        self.env, self.agent = env, agent
        self.on_stats, self.on_step = on_stats, on_step
        self.output = None           # the env's output the agent answers next
        self.actions = None          # the agent's answer the env steps next
        self.steps = 0

    def step(self) -> None:
        """The agent answers the env's latest output (at the first call: the start)."""
        if self.output is None:
            self.output = self.env.start()
        elif self.actions is None:
            raise Stalled(f'no action after batch step {self.steps}')
        else:
            self.output = self.env.on_action(self.actions)
            if self.output is None:
                raise Stalled(f'the env stepped nothing after batch step {self.steps}: '
                              f'{self.env.counters}')
        output = self.output
        if self.on_step is not None:
            self.on_step(output)
        answers = self.agent.on_reward(output.reward) if output.reward is not None else []
        answers += self.agent.on_state(output.state)
        actions = None
        for answer, stats in answers:
            if stats is not None and self.on_stats is not None:
                self.on_stats(stats)
            if answer is not None:
                if actions is not None:
                    raise Stalled('the agent answered one batch with two messages')
                actions = answer
        self.actions = actions
        self.steps += 1


def run(env, agent, until: Callable[[], bool], on_stats: Callable | None = None,
        on_step: Callable | None = None) -> int:
    """Steps until ``until()`` (checked after every batch step); ``on_stats(rows)`` gets every
    batch of finished-episode statistics, ``on_step(output)`` every env output. Returns the
    number of batch steps."""
    pair = Lockstep(env, agent, on_stats, on_step)
    while True:
        pair.step()
        if until():
            return pair.steps
