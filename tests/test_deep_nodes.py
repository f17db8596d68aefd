"""The deep learners through the nodes (env node + agent node, separate processes) on Gymnasium
envs with Box observations: a seeded run is the in-process run of the same seeds, step for
step (every episode's return, and the learner's whole state when training ends: weights,
optimiser moments, replay buffer, generator), with one env and with 16, and with Box actions
on continuous_action; an agent refuses an env whose spaces its learner cannot handle; a
recorded CartPole run is analysed from its bag; the demos' parameters files are the study's
presets, and so are the learning tier's. In the learning tier: PPO and DQN through the nodes
solve CartPole-v1 (Gymnasium's threshold) with `make demo DEMO=ppo` and `DEMO=dqn`'s
parameters, and PPO solves Acrobot-v1 (-100, the threshold) and Pendulum-v1 (-200)."""
import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from ament_index_python.packages import get_package_share_directory

from rl_agent_node import checkpoints
from rl_agent_node.algorithms import ALGORITHMS
from rl_bag.launch import Recording
from rl_bringup.deep_demo import default_params_file
from rl_env_node.envs.gym_env import GymConfig
from rl_experiments.deep_rl_study import PRESETS
from rl_experiments.in_process import run_in_process
from rl_runtime.launching import node_command, node_parameters
from rl_runtime.run_launch import AGENT_STATUS, RunDescription, start_run

SEED = 5
# Short runs that still learn a lot per step: DQN's gradient steps from its 200th transition,
# PPO's updates every 64 steps of every env (4 epochs of minibatches of 64).
PARAMETERS = {
    'dqn': dict(learning_starts=200, train_every=2, target_update_every=50, buffer_size=5000,
                exploration_steps=2000, hidden_units=32),
    'ppo': dict(n_steps=64, n_epochs=4, batch_size=64, hidden_units=32),
}


def through_the_nodes(harness, tmp_path, env_id, algorithm, num_envs, episodes):
    """(the training episodes' statistics, and where training stood and the learner's state
    in the agent's checkpoint of when training ended)."""
    namespace = f'/{algorithm}{num_envs}'
    save = tmp_path / 'agent.npz'
    monitor = harness.monitor(namespace)
    _, agent = start_run(harness.launch, monitor, RunDescription(
        namespace, {'env_id': env_id, 'seed': SEED, 'num_envs': num_envs},
        {'algorithm': algorithm, 'seed': SEED, 'train_episodes': episodes,
         'save_path': str(save), **PARAMETERS[algorithm]}))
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
    ('CartPole-v1', 'dqn', 1, 60),
    ('CartPole-v1', 'dqn', 16, 160),
    ('CartPole-v1', 'ppo', 1, 60),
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


def test_a_bad_learner_parameter_stops_the_agent_naming_it(ros_domain):
    command = node_command('rl_agent_node', 'agent_node', parameters={
        'algorithm': 'dqn', 'epsilon': 0.5, 'epsilon_min': 0.9})
    result = subprocess.run(command, env=ros_domain, capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 2, result.stderr
    assert "invalid parameter 'epsilon_min': 0.9 is above epsilon 0.5" in result.stderr
    assert 'Traceback' not in result.stderr


def analyze(bag, out) -> str:
    result = subprocess.run([sys.executable, '-m', 'rl_bag.bag_cli', 'analyze', str(bag), '-o',
                             str(out)], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert (out / 'learning_curve.png').read_bytes()[:4] == b'\x89PNG'
    return (out / 'summary.txt').read_text()


def test_a_recorded_cartpole_run_is_analysed_from_its_bag(run_harness, tmp_path):
    recording = Recording(str(tmp_path), name='cartpole', namespace='/rec',
                          ready_dir=str(tmp_path))
    monitor = run_harness.monitor('/rec')
    env, agent = start_run(run_harness.launch, monitor, RunDescription(
        '/rec', {'env_id': 'CartPole-v1', 'seed': 3, 'num_envs': 4, 'max_episode_steps': 100},
        {'algorithm': 'ppo', 'seed': 3, 'train_episodes': 30, **PARAMETERS['ppo']},
        recording=recording))
    recorder = next(p for p in run_harness.processes if p.name == 'recorder')
    assert monitor.spin_until(lambda: len(monitor.evaluation_episodes()) >= 4, 120), \
        agent.log()
    for proc in (agent, env, recorder):
        assert proc.stop() == 0, proc.log()
    summary = analyze(tmp_path / 'cartpole', tmp_path / 'analysis')
    assert 'CartPole-v1' in summary
    assert 'Success rate:         n/a: CartPole has no goal: its episodes end by failing' \
        in summary
    assert "Reward threshold:     475 (the env spec's); mean return of the last " in summary
    rows = (tmp_path / 'analysis' / 'episodes.csv').read_text().splitlines()
    assert len(rows) - 1 >= 34      # a header, then every episode ended before the stop


CARTPOLE_THRESHOLD = 475.0   # Gymnasium's reward_threshold of CartPole-v1
# The learning tier's params files beyond the demos': (learner, env) -> rl_bringup/config file.
SOLVED_PARAMS = {('ppo', 'Acrobot-v1'): 'ppo_acrobot.yaml',
                 ('ppo', 'Pendulum-v1'): 'ppo_pendulum.yaml'}


def config_file(name: str) -> str:
    return os.path.join(get_package_share_directory('rl_bringup'), 'config', name)


@pytest.mark.parametrize('algorithm, env_id, params_file', [
    ('ppo', 'CartPole-v1', default_params_file('ppo')),
    ('dqn', 'CartPole-v1', default_params_file('dqn')),
    *[(algorithm, env_id, config_file(name))
      for (algorithm, env_id), name in SOLVED_PARAMS.items()]])
def test_a_params_file_is_the_study_preset(algorithm, env_id, params_file):
    """The demos' and the learning tests' parameters files are deep_rl_study's presets, so the
    learning tests below train what the study measured."""
    n_envs, _, preset = PRESETS[(algorithm, env_id)]
    agent = node_parameters(params_file, 'agent_node')
    assert agent['algorithm'] == algorithm
    assert {name: agent[name] for name in preset} == preset
    env = node_parameters(params_file, 'env_node')
    assert env['env_id'] == env_id and env['num_envs'] == n_envs


def solves_through_the_nodes(harness, tmp_path, params_file: str,
                             greedy_floor: float | None = None) -> None:
    """The parameters file's run: the agent trains until the mean return of its last 100
    training episodes reaches its solved_return, then acts greedily; the greedy policy's
    mean return over 16 episodes reaches ``greedy_floor`` (default: that target too); the
    recorded bag is analysed against the env spec's threshold."""
    agent_parameters = node_parameters(params_file, 'agent_node')
    algorithm, target = agent_parameters['algorithm'], agent_parameters['solved_return']
    namespace = f'/{algorithm}'
    recording = Recording(str(tmp_path), name=algorithm, namespace=namespace,
                          ready_dir=str(tmp_path))
    monitor = harness.monitor(namespace)
    env, agent = start_run(harness.launch, monitor, RunDescription(
        namespace, params_file=params_file, recording=recording))
    recorder = next(p for p in harness.processes if p.name == 'recorder')
    budget = agent_parameters['train_episodes']
    assert monitor.spin_until(lambda: len(monitor.evaluation_episodes()) >= 16, 3000), \
        agent.log()
    assert monitor.spin_until(
        lambda: monitor.status(AGENT_STATUS).get('solved_episodes', 0) > 0, 10), agent.log()
    solved = monitor.status(AGENT_STATUS)['solved_episodes']
    trained = [e['return'] for e in monitor.training_episodes()[:solved]]
    print(f'solved after {solved} training episodes ({budget} allowed), '
          f'last-100 mean {np.mean(trained[-100:]):.1f}')
    assert 100 <= solved < budget
    assert np.mean(trained[-100:]) >= target
    greedy = [e['return'] for e in monitor.evaluation_episodes()[:16]]
    print(f'greedy mean of {len(greedy)} episodes {np.mean(greedy):.1f}')
    assert np.mean(greedy) >= (target if greedy_floor is None else greedy_floor), greedy
    for proc in (agent, env, recorder):
        assert proc.stop() == 0, proc.log()
    summary = analyze(tmp_path / algorithm, tmp_path / 'analysis')
    threshold = gym.spec(node_parameters(params_file, 'env_node')['env_id']).reward_threshold
    if threshold is not None:
        assert f"Reward threshold:     {threshold:g} (the env spec's); mean return of the " \
            "last 100 training episodes" in summary and '(reached)' in summary


@pytest.mark.learning
def test_ppo_through_the_nodes_solves_cartpole(run_harness, tmp_path):
    solves_through_the_nodes(run_harness, tmp_path, default_params_file('ppo'))


@pytest.mark.learning
def test_dqn_through_the_nodes_solves_cartpole(run_harness, tmp_path):
    """One env, both seeds 0: the study's seed 0, which solves in one process."""
    solves_through_the_nodes(run_harness, tmp_path, default_params_file('dqn'))


@pytest.mark.learning
def test_ppo_through_the_nodes_solves_acrobot(run_harness, tmp_path):
    """Eight envs, both seeds 0 (-100, Gymnasium's threshold). Gymnasium's criterion is on
    the training episodes; the argmax of the categorical policy it has then can, from some
    starts, swing for all 500 steps without reaching the line, so the greedy mean is held
    only above a random policy's (-500)."""
    solves_through_the_nodes(run_harness, tmp_path, config_file('ppo_acrobot.yaml'),
                             greedy_floor=-400.0)


@pytest.mark.learning
def test_ppo_through_the_nodes_solves_pendulum(run_harness, tmp_path):
    """Four envs, Box actions, both seeds 0: the study's seed 0, step for step (-200;
    Pendulum-v1's spec has no threshold). Sixteen greedy episodes from random starts vary
    widely, so their mean is held to -300 (a random policy's is about -1,200)."""
    solves_through_the_nodes(run_harness, tmp_path, config_file('ppo_pendulum.yaml'),
                             greedy_floor=-300.0)
