"""Which envs have a goal: Gymnasium's own ids, named as their docs name them."""
from rl_core.goals import (SUCCESS_NONE, SUCCESS_RETURN, SUCCESS_TERMINATED, env_name, goal_of,
                           no_goal_reason, success_rule)


def test_goals_are_gymnasiums_own_ids_only():
    assert env_name('Taxi-v4') == 'Taxi' and env_name('MountainCarContinuous-v0') == \
        'MountainCarContinuous'
    assert goal_of('FrozenLake8x8-v1').reached == 'reached the goal'
    assert goal_of('my_module:Taxi-v4') is None and goal_of('ns/Taxi-v4') is None
    assert no_goal_reason('CartPole-v1').startswith('CartPole has no goal')


def test_an_agent_counts_terminations_only_where_the_goal_is_the_only_one():
    rule = success_rule
    assert rule({'env_id': 'Taxi-v4'}) == rule({'env_id': 'CliffWalking-v1'}) == \
        SUCCESS_TERMINATED
    assert rule({'env_id': 'FrozenLake-v1'}) == SUCCESS_RETURN     # holes terminate too
    assert rule({'env_id': 'corridor_env:Corridor-v0'}) == rule({}) == SUCCESS_RETURN
    assert rule({'env_id': 'CartPole-v1'}) == SUCCESS_NONE          # a fall terminates
