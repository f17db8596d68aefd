"""Which envs have a goal, and what reaching it is, each as the env's own definition states
it (the "Episode End" of its Gymnasium documentation). Read by the agent (its running success
rate) and by the analysis of a bag (the success rate it prints)."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Goal:
    """What reaching an env's goal is, as the env's own definition (the "Episode End" of its
    Gymnasium documentation) states it."""
    reached: str                 # in words: '... reached the goal'
    # True: the episode terminates there and nowhere else (every other end is a truncation), so
    # a terminated episode reached it, told by the final reward row's ``terminated``. False:
    # the goal is the only reward above 0 (FrozenLake: a hole terminates too, with reward 0).
    only_termination: bool


# Gymnasium's own ids (name without its version); a ``module:`` id is the user's env: no goal
# we know.
GOALS = {
    'FrozenLake': Goal('reached the goal', False),
    'FrozenLake8x8': Goal('reached the goal', False),
    'CliffWalking': Goal('reached the goal', True),
    'Taxi': Goal('dropped the passenger off', True),
    'MountainCar': Goal('reached the flag', True),
    'MountainCarContinuous': Goal('reached the flag', True),
    'Acrobot': Goal('raised the tip to the target height', True),
}
NO_GOAL = {
    'CartPole': 'CartPole has no goal: its episodes end by failing (the pole falls or the cart '
                'leaves the track) or at the step limit',
    'Pendulum': 'Pendulum has no goal: it never terminates, its episodes end at the step limit',
    'Blackjack': 'Blackjack has no goal: every hand ends by a stick or a bust, won, drawn or '
                 'lost (its return says which)',
}


def env_name(env_id: str) -> str:
    """``Taxi-v4`` -> ``Taxi``; '' for a user's env (``module:Name-v0``, ``ns/Name-v0``)."""
    if ':' in env_id or '/' in env_id:
        return ''
    name, _, version = env_id.rpartition('-v')
    return name if name and version.isdigit() else env_id


def goal_of(env_id: str) -> Goal | None:
    return GOALS.get(env_name(env_id))


def no_goal_reason(env_id: str) -> str:
    """Why a run has no success rate: the env's own definition where we know it."""
    return NO_GOAL.get(env_name(env_id)) or (
        f'{env_id or "the env"} is not an env whose goal we know (the returns and lengths say '
        'how it went)')


def reached(goal: Goal | None, episode_return: float, terminated: bool | None) -> int | None:
    """1 if the episode reached the goal, 0 if not; None where the env has no goal, or the
    bag lacks the episode's final reward row that would tell."""
    if goal is None:
        return None
    if not goal.only_termination:
        return int(episode_return > 0.0)
    return None if terminated is None else int(terminated)



# How an agent tells a success (rl_agent_node.agent_server.AgentCore):
SUCCESS_TERMINATED = 'terminated'   # the goal is the env's only termination
SUCCESS_RETURN = 'return'           # return > 0: FrozenLake's goal, and any env we do not know
SUCCESS_NONE = 'none'               # the env has no goal: no success rate (NaN)


def success_rule(description: dict) -> str:
    """The agent's success rule for the run's env (its description's ``env_id``)."""
    env_id = str(description.get('env_id', '') or '')
    goal = goal_of(env_id)
    if goal is not None:
        return SUCCESS_TERMINATED if goal.only_termination else SUCCESS_RETURN
    return SUCCESS_NONE if env_name(env_id) in NO_GOAL else SUCCESS_RETURN
