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

from collections import deque
from typing import Callable


class Stalled(RuntimeError):
    """The agent answered nothing the env could step: in one process nothing else would."""


class Lockstep:
    """One env server and one agent stream server handing their outputs to each other, one
    agent answer per :meth:`step`: what :func:`run` loops over, and what several pairs stepped
    in turn (the synchronous A2C twin) share.

    The env's outputs wait in a queue, oldest first, as they would in the agent's subscription:
    with one lane the queue holds one output at a time (strict lock-step); with L lanes the L
    lanes take turns in the order the nodes see them (the agent answers lane 1 while the env
    steps lane 0, and so on), so a seeded run is the same run here and through the nodes."""

    def __init__(self, env, agent, on_stats: Callable | None = None,
                 on_step: Callable | None = None):
        self.env, self.agent = env, agent
        self.on_stats, self.on_step = on_stats, on_step
        self.pending: deque = deque()   # env outputs the agent has yet to answer, oldest first
        self.actions = None             # the agent's last answer, stepped at the next step
        self.started = False
        self.steps = 0

    def step(self) -> None:
        """The env steps the agent's last answer (at the first call: starts), then the agent
        answers the oldest output waiting."""
        if not self.started:
            self.pending.extend(self.env.start())
            self.started = True
        elif self.actions is not None:
            outputs = self.env.on_action(self.actions)
            if not outputs:
                raise Stalled(f'the env stepped nothing after agent step {self.steps}: '
                              f'{self.env.counters}')
            self.pending.extend(outputs)
        self.actions = None
        if not self.pending:
            raise Stalled(f'no action after agent step {self.steps}')
        output = self.pending.popleft()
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
    """Steps until ``until()`` (checked after every agent answer); ``on_stats(rows)`` gets every
    batch of finished-episode statistics, ``on_step(output)`` every env output. Returns the
    number of agent answers (batch steps: one per lane stepped)."""
    pair = Lockstep(env, agent, on_stats, on_step)
    while True:
        pair.step()
        if until():
            return pair.steps
