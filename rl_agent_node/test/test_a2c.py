"""The synchronous A2C twin: a pure function of its seed, and it learns slippery FrozenLake."""
import numpy as np
import pytest

from a2c_scaling import frozen_lake_success, make_lake, steps_to_target
from rl_agent_node.a2c import train_a2c
from rl_agent_node.actor_critic import ActorCriticConfig, flatten


def test_the_same_seed_gives_the_same_parameters():
    config = ActorCriticConfig()
    runs = [train_a2c(make_lake, 3, config, seed, 3000, eval_every=1000,
                      evaluate=frozen_lake_success) for seed in (4, 4, 5)]
    same, again, other = runs
    assert same.learner.version > 0
    assert np.array_equal(flatten(same.learner.params), flatten(again.learner.params))
    assert same.evaluations == again.evaluations and same.episodes == again.episodes
    assert not np.array_equal(flatten(same.learner.params), flatten(other.learner.params))
    # Every gradient reached the learner at once, against its newest parameters.
    assert same.learner.staleness()['max'] == 0
    assert same.learner.staleness()['count'] == same.learner.version


def test_a_run_stops_at_its_step_budget():
    run = train_a2c(make_lake, 2, ActorCriticConfig(), 0, 501)
    assert run.env_steps == 501 and run.evaluations == [] and run.steps_to_target is None
    with pytest.raises(ValueError, match='workers must be at least 1'):
        train_a2c(make_lake, 0, ActorCriticConfig(), 0, 10)


@pytest.mark.parametrize('workers, seed', [(1, 0), (4, 1)])
def test_a2c_learns_slippery_4x4(workers, seed):
    """The greedy policy reaches an exact success probability of 0.70 (the best stationary
    policy has 0.740) well within the budget; a2c_scaling.py measures how soon over seeds."""
    run = steps_to_target(workers, ActorCriticConfig(), seed, max_env_steps=120_000)
    assert run.steps_to_target is not None, run.evaluations[-5:]
    assert frozen_lake_success(run.learner.greedy_policy()) >= 0.70
