"""The deep learners in one process: PPO and DQN learn CartPole-v1 to Gym's reward threshold
(the mean return of the last 100 training episodes >= 475) with the study's presets; seeded
runs repeat exactly, and a seeded Pendulum run (Box actions) is the nodes' run."""
import numpy as np
import pytest

from rl_env_node.envs.gym_env import GymConfig
from rl_experiments.deep_in_process import LEARNERS, evaluate, train
from rl_experiments.deep_rl_study import PRESETS
from rl_experiments.in_process import run_in_process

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


@pytest.mark.parametrize('algorithm', ['ppo', 'td3'])
def test_a_seeded_pendulum_run_is_the_nodes_run(algorithm):
    """Box actions reach the env in the space's dtype, as the env node hands them over, so
    the study's seed is the nodes' run of the same seeds (rl_experiments.in_process, which
    steps the nodes' own servers): every return, and the learner's whole state."""
    n_envs, _, changes = PRESETS[(algorithm, 'Pendulum-v1')]
    config = LEARNERS[algorithm][0](**{**changes, 'learning_starts': 300}
                                   if algorithm == 'td3' else changes)
    steps = 1200 * n_envs       # an update of ppo's (1,024 steps) and td3's from step 300
    run = train('Pendulum-v1', algorithm, config, 2, n_envs, steps)
    nodes = run_in_process(GymConfig(), 2, algorithm, config, 2, len(run.returns),
                           num_envs=n_envs, env_id='Pendulum-v1')
    assert run.returns == nodes.returns[:len(run.returns)]
    here, there = run.learner.state_dict(), nodes.algo.state_dict()
    assert sorted(here) == sorted(there)
    assert all(np.array_equal(here[k], there[k]) if isinstance(here[k], np.ndarray)
               else here[k] == there[k] for k in here)
