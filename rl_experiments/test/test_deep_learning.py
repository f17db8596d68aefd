"""The deep learners in one process: PPO, DQN and A3C learn CartPole-v1 to Gym's reward
threshold (the mean return of the last 100 training episodes >= 475) with the study's presets;
seeded runs repeat exactly, and a seeded Pendulum run (Box actions) is the nodes' run."""
import numpy as np
import pytest

from rl_agent_node.actor_critic import ActorCriticConfig
from rl_core.batches import Transitions
from rl_env_node.envs.gym_env import GymConfig
from rl_experiments.deep_in_process import LEARNERS, A3CTeam, evaluate, train
from rl_experiments.deep_rl_study import ENVS_PER_WORKER, PRESETS
from rl_experiments.in_process import run_in_process

THRESHOLD = 475.0


def preset_run(algorithm, env_id, seed, max_steps=None):
    n_envs, budget, changes = PRESETS[(algorithm, env_id)]
    return train(env_id, algorithm, LEARNERS[algorithm][0](**changes), seed, n_envs,
                 max_steps or budget, THRESHOLD,
                 envs_per_worker=ENVS_PER_WORKER.get((algorithm, env_id), 1))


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


@pytest.mark.learning
def test_a3c_workers_reach_the_cartpole_reward_threshold():
    run = preset_run('a3c', 'CartPole-v1', seed=0)
    assert run.solved, f'last-100 mean {run.last_mean()} after {run.env_steps} transitions'
    # The run stops at the threshold while the policy still changes, so its greedy policy
    # need not be at 475 yet; it is far above a random one's 22.
    assert np.mean(evaluate(run.learner, 'CartPole-v1', 10, seed=1000)) >= 400


def test_each_a3c_worker_sends_one_gradient_over_its_rows_segments():
    config = ActorCriticConfig(inputs='vector', hidden_units=8, n_steps=5)
    team = A3CTeam(config, 4, 2, seed=0, n_envs=4, envs_per_worker=2)
    assert [w.rows for w in team.workers] == [(0, 1), (2, 3)]
    rows, states = np.arange(4), np.zeros((4, 4))
    for _ in range(5):      # no episode ends: every row's segment fills up at step 5
        actions = team.act(rows, states)
        team.learn(Transitions(rows, states, actions, np.ones(4), states, np.zeros(4, bool),
                               np.zeros(4, bool)))
    # One gradient per worker over both its rows' five-step segments.
    assert team.learner.version == 2 and team.learner.transitions == 20
    with pytest.raises(ValueError, match='envs_per_worker'):
        A3CTeam(config, 4, 2, seed=0, n_envs=4, envs_per_worker=3)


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
