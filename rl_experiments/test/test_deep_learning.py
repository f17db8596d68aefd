"""The deep learners in one process: PPO and DQN learn CartPole-v1 to Gym's reward threshold
(the mean return of the last 100 training episodes >= 475) with the study's presets; seeded
runs repeat exactly."""
import numpy as np
import pytest

from rl_experiments.deep_in_process import LEARNERS, evaluate, train
from rl_experiments.deep_rl_study import PRESETS

THRESHOLD = 475.0


def preset_run(algorithm, env_id, seed, max_steps=None):
    n_envs, budget, changes = PRESETS[(algorithm, env_id)]
    return train(env_id, algorithm, LEARNERS[algorithm][0](**changes), seed, n_envs,
                 max_steps or budget, THRESHOLD)


@pytest.mark.learning
def test_ppo_reaches_the_cartpole_reward_threshold():
    run = preset_run('ppo', 'CartPole-v1', seed=0)
    assert run.solved, f'last-100 mean {run.last_mean()} after {run.env_steps} transitions'
    assert np.mean(run.returns[-100:]) >= THRESHOLD
    # The greedy policy it ends with holds the pole as well.
    assert np.mean(evaluate(run.learner, 'CartPole-v1', 10, seed=1000)) >= THRESHOLD


@pytest.mark.learning
def test_dqn_reaches_the_cartpole_reward_threshold():
    run = preset_run('dqn', 'CartPole-v1', seed=0)
    assert run.solved, f'last-100 mean {run.last_mean()} after {run.env_steps} transitions'
    assert np.mean(evaluate(run.learner, 'CartPole-v1', 10, seed=1000)) >= THRESHOLD


@pytest.mark.parametrize('algorithm', ['dqn', 'ppo', 'a3c'])
def test_a_seeded_run_is_exactly_reproducible(algorithm):
    runs = [preset_run(algorithm, 'CartPole-v1', seed, max_steps=2000) for seed in (3, 3, 4)]
    same, again, other = runs
    assert same.returns == again.returns and same.env_steps == again.env_steps == 2000
    assert all(np.array_equal(same.learner.params[k], again.learner.params[k])
               for k in same.learner.params)
    assert same.returns != other.returns
