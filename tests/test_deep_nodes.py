"""The deep learners through the nodes (env node + agent node, separate processes) on Gymnasium
envs with Box observations: a seeded run is the in-process run of the same seeds, step for
step (every episode's return, and the learner's whole state when training ends: weights,
optimiser moments, replay buffer, generator), with one env and with 16, and with Box actions
on continuous_action; an agent refuses an env whose spaces its learner cannot handle."""
import numpy as np
import pytest

from rl_agent_node import checkpoints
from rl_agent_node.algorithms import ALGORITHMS
from rl_env_node.envs.gym_env import GymConfig
from rl_experiments.in_process import run_in_process
from rl_runtime.run_launch import start_run

SEED = 5
# Short runs that still learn a lot per step: DQN's gradient steps from its 200th transition,
# PPO's updates every 64 steps of every env (4 epochs of minibatches of 64).
PARAMETERS = {
    'dqn': dict(learning_starts=200, train_every=2, target_update_every=50, buffer_size=5000,
                exploration_steps=2000, hidden_units=32),
    'ppo': dict(n_steps=64, n_epochs=4, batch_size=64, hidden_units=32),
}


def through_the_nodes(harness, tmp_path, env_id, algorithm, num_envs, episodes):
    """(the training episodes' statistics, the agent's checkpoint of when training ended)."""
    namespace = f'/{algorithm}{num_envs}'
    save = tmp_path / 'agent.npz'
    monitor = harness.monitor(namespace)
    _, agent = start_run(harness.launch, monitor, namespace,
                         env_parameters={'env_id': env_id, 'seed': SEED,
                                         'num_envs': num_envs},
                         agent_parameters={'algorithm': algorithm, 'seed': SEED,
                                           'train_episodes': episodes,
                                           'save_path': str(save),
                                           **PARAMETERS[algorithm]})
    # Written once when training ends (atomically), then only at shutdown.
    assert monitor.spin_until(lambda: save.exists(), 300), agent.log()
    state, learner = checkpoints.load(str(save))
    assert monitor.spin_until(lambda: len(monitor.training_episodes()) >= episodes, 30)
    return monitor.training_episodes(), state, learner


def assert_same_state(saved: dict, here: dict) -> None:
    assert sorted(saved) == sorted(here)
    for key, value in here.items():
        if isinstance(value, np.ndarray):
            assert np.array_equal(saved[key], value), key
        else:
            assert saved[key] == value, key


@pytest.mark.parametrize('env_id, algorithm, num_envs, episodes', [
    ('CartPole-v1', 'dqn', 1, 100),
    ('CartPole-v1', 'dqn', 16, 160),
    ('CartPole-v1', 'ppo', 1, 100),
    ('CartPole-v1', 'ppo', 16, 160),
    ('Pendulum-v1', 'ppo', 2, 4),          # Box actions, on continuous_action
])
def test_a_deep_learner_through_the_nodes_is_the_in_process_run(
        run_harness, tmp_path, env_id, algorithm, num_envs, episodes):
    stats, state, learner = through_the_nodes(run_harness, tmp_path, env_id, algorithm,
                                              num_envs, episodes)
    config = ALGORITHMS[algorithm].config_cls(**PARAMETERS[algorithm])
    here = run_in_process(GymConfig(), SEED, algorithm, config, SEED, episodes,
                          num_envs=num_envs, env_id=env_id)
    # Every training episode of the in-process run (those that ended in the batch step where
    # training did), in the same order, with the same return; the nodes' run goes on
    # greedily, and the episodes under way at the switch end later.
    trained = len(here.returns)
    assert trained >= episodes and not any(here.evaluation)
    assert [(e['env_index'], e['episode_id'], e['return']) for e in stats[:trained]] == \
        list(zip(here.env_index, here.episode_id, here.returns))
    assert state.train_episodes_done == here.algo_core.train_episodes_done == trained
    assert_same_state(learner, here.algo.state_dict())
    assert here.algo.updates > 0


def test_an_agent_refuses_an_env_whose_actions_its_learner_cannot_take(run_harness):
    run_harness.start_env(namespace='/pendulum', parameters={'env_id': 'Pendulum-v1'})
    agent = run_harness.start_agent(namespace='/pendulum', parameters={'algorithm': 'dqn'})
    monitor = run_harness.monitor('/pendulum')
    assert monitor.spin_until(lambda: 'dqn takes Discrete actions (from 0); Pendulum-v1 has '
                                      'Box(float32, [1]) actions' in agent.log(), 60), agent.log()
