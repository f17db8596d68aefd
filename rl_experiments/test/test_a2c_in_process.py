"""The synchronous A2C twin on the rollout loop: a pure function of its seed, and it learns
slippery FrozenLake."""
import numpy as np
import pytest

from rl_agent_node.a3c import A3CWorkerConfig
from rl_agent_node.actor_critic import flatten
from rl_env_node.envs.frozen_lake import FrozenLakeConfig
from rl_experiments.a2c_in_process import LakeScore, train_a2c

LAKE = FrozenLakeConfig()          # 4x4, slippery, truncated after 100 steps


def test_the_same_seed_gives_the_same_parameters():
    config = A3CWorkerConfig()
    runs = [train_a2c(LAKE, 3, config, seed, 3000, eval_every=1000) for seed in (4, 4, 5)]
    same, again, other = runs
    assert same.learner.version > 0
    assert np.array_equal(flatten(same.learner.params), flatten(again.learner.params))
    assert same.evaluations == again.evaluations and same.episodes == again.episodes
    assert not np.array_equal(flatten(same.learner.params), flatten(other.learner.params))
    # Every gradient reached the learner at once, against its newest parameters.
    assert same.learner.staleness()['max'] == 0
    assert same.learner.staleness()['count'] == same.learner.version
    # The workers' transitions are the env steps, all turned into gradients or pending.
    assert sum(w.transitions + sum(w.pending().values()) for w in same.workers) \
        == same.env_steps == 3000


def test_a_run_stops_at_its_step_budget_and_a_delay_makes_gradients_stale():
    run = train_a2c(LAKE, 2, A3CWorkerConfig(), 0, 501)
    assert run.env_steps == 501 and run.evaluations == [] and run.steps_to_target is None
    with pytest.raises(ValueError, match='workers must be at least 1'):
        train_a2c(LAKE, 0, A3CWorkerConfig(), 0, 10)
    delayed = train_a2c(LAKE, 2, A3CWorkerConfig(), 0, 2000, delay=3)
    staleness = delayed.learner.staleness()
    assert staleness['count'] > 0 and staleness['max'] >= 3


@pytest.mark.parametrize('workers, seed', [(1, 0), (4, 1)])
def test_a2c_learns_slippery_4x4(workers, seed):
    """The greedy policy reaches an exact success probability of 0.70 (the best stationary
    policy has 0.740) well within the budget; a3c_study measures how soon over seeds."""
    run = train_a2c(LAKE, workers, A3CWorkerConfig(), seed, 120_000, eval_every=1000,
                    stop_at=0.70)
    assert run.steps_to_target is not None, run.evaluations[-5:]
    assert LakeScore(LAKE)(run.learner.greedy_policy()) >= 0.70
