"""Planning and Q-network agents as node processes: the model on the wire, greedy planners,
bad parameters, and in-process runs that match node runs step for step."""
import math

import numpy as np
import pytest
import rclpy
from std_msgs.msg import Float64MultiArray

from rl_agent_node.finite_horizon import policy_return
from rl_agent_node.planning import ValueIteration, ValueIterationConfig
from rl_agent_node.q_learning import QLearningConfig
from rl_agent_node.q_network import QNetworkConfig
from rl_core.tabular_model import TabularModel
from rl_experiments.in_process import run_in_process
from rl_experiments.node_run import (agent_parameters, env_parameters, matches_snapshots,
                                 run_through_nodes)
from rl_env_node.envs.frozen_lake import FrozenLakeConfig, make_frozen_lake, tabular_model
from rl_msgs_py import contract
from rl_msgs_py.model_codec import decode_model_run, encode_model
from rl_runtime.run_launch import RunDescription, start_run

DETERMINISTIC = FrozenLakeConfig(is_slippery=False)
SLIPPERY = FrozenLakeConfig()


@pytest.fixture
def rclpy_context(ros_domain):
    rclpy.init()
    yield ros_domain
    rclpy.try_shutdown()


def test_env_latches_its_exact_model(run_harness):
    run_harness.start_env(namespace='/wire', parameters={'map_name': '8x8',
                                                         'max_episode_steps': 200})
    monitor = run_harness.monitor('/wire')
    got = []
    monitor.create_subscription(Float64MultiArray, contract.TOPIC_MODEL,
                                lambda msg: got.append(decode_model_run(msg)),
                                contract.LATCHED_QOS)
    assert monitor.spin_until(lambda: got and monitor.description, 30), 'no model on /wire/model'
    want = tabular_model(make_frozen_lake(FrozenLakeConfig(map_name='8x8')))
    run_id, model = got[0]
    assert run_id == monitor.description['run_id']          # whose model it is (contract v3)
    assert monitor.description['contract_version'] == 3
    assert np.array_equal(model.transition, want.transition)
    assert np.array_equal(model.reward, want.reward)
    assert np.array_equal(model.terminal, want.terminal) and model.start == want.start


def test_taxi_latches_its_start_distribution(run_harness):
    """Taxi starts in any of 300 states, CliffWalking in one: the model says so."""
    import gymnasium as gym

    for env_id in ('Taxi-v4', 'CliffWalking-v1'):
        ns = '/' + env_id.split('-')[0].lower()
        run_harness.start_env(namespace=ns, parameters={'env_id': env_id})
        monitor = run_harness.monitor(ns)
        got = []
        monitor.create_subscription(Float64MultiArray, contract.TOPIC_MODEL,
                                    lambda msg: got.append(decode_model_run(msg)),
                                    contract.LATCHED_QOS)
        assert monitor.spin_until(lambda: got and monitor.description, 60), env_id
        run_id, model = got[0]
        assert run_id == monitor.description['run_id']
        initial = gym.make(env_id).unwrapped.initial_state_distrib
        assert np.allclose(model.start_distribution, initial, rtol=0, atol=1e-12)
        assert (np.count_nonzero(model.start_distribution), model.start) == \
            ((300, 1) if env_id == 'Taxi-v4' else (1, 36))


@pytest.mark.parametrize('algorithm', ['value_iteration', 'policy_iteration'])
def test_planner_walks_the_surveys_path_through_the_nodes(run_harness, algorithm):
    ns = f'/{algorithm}'
    run_harness.start_env(namespace=ns, parameters={'is_slippery': False})
    agent = run_harness.start_agent(namespace=ns, parameters={
        'algorithm': algorithm, 'discount': 0.9, 'reward_convention': 'survey',
        'mode': 'eval'})
    monitor = run_harness.monitor(ns)
    assert monitor.spin_until(lambda: len(monitor.evaluation_episodes()) >= 5
                              and monitor.q_table is not None, 60)
    # Every greedy episode is the six-step path to the goal.
    assert all(e['return'] == 1.0 and e['length'] == 6
               for e in monitor.evaluation_episodes()[:5])
    want = ValueIteration(ValueIterationConfig(discount=0.9, reward_convention='survey')).plan(
        tabular_model(make_frozen_lake(DETERMINISTIC)))
    assert np.allclose(monitor.q_table, want.q, atol=1e-9)
    log = run_harness.log(agent)
    assert 'model received: 16 states x 4 actions' in log
    assert '-1.000000' in log and '↓ → ↓ ←' in log      # utilities grid and arrows


@pytest.mark.parametrize('algorithm, config', [
    ('q_learning', QLearningConfig(epsilon_decay=0.99)),
    ('q_network', QNetworkConfig(learning_rate=0.05, hidden_units=8, use_bias=True,
                                 replay_capacity=200, batch_size=8, target_update_every=25,
                                 epsilon_decay=0.99)),
])
def test_in_process_and_node_runs_agree_for_the_same_seed(rclpy_context, tmp_path, algorithm,
                                                          config):
    train, evaluate, every, seed = 150, 20, 50, 5
    here = run_in_process(SLIPPERY, seed, algorithm, config, seed, train, evaluate,
                          checkpoint_every=every)
    there = run_through_nodes(env_parameters(SLIPPERY, seed),
                              agent_parameters(algorithm, config, seed, train, every),
                              train, evaluate, namespace=f'/agree_{algorithm}',
                              log_dir=str(tmp_path), env=rclpy_context)
    assert there.returns == here.returns and there.lengths == here.lengths
    assert there.evaluation == here.evaluation
    assert matches_snapshots(there.q_tables, here.q_snapshots + [np.array(here.algo.q)])
    assert len(there.q_tables) == there.snapshots_expected == 4     # none lost


def test_q_network_learns_slippery_4x4_through_the_nodes(run_harness):
    # Seed 2 of this configuration converges; others do not (see compare_q_agents): the
    # survey's instability is real, so the test pins the seed. 16 envs in every message: the
    # same learning in a sixteenth of the round trips.
    config, envs, namespace = QNetworkConfig(learning_rate=0.1, epsilon_decay=0.995), 16, '/qnet'
    monitor = run_harness.monitor(namespace)
    start_run(run_harness.launch, monitor, RunDescription(
        namespace, {**env_parameters(SLIPPERY, 2), 'num_envs': envs},
        agent_parameters('q_network', config, 2, 800)))
    assert monitor.spin_until(lambda: len(monitor.evaluation_episodes()) >= envs + 500
                              and monitor.q_tables_received >= 1, 600), \
        (len(monitor.training_episodes()), len(monitor.evaluation_episodes()))
    # The first envs may have started mid-switch.
    evals = np.array([e['return'] for e in monitor.evaluation_episodes()[envs:envs + 500]])
    rate = float(np.mean(evals > 0))
    exact = policy_return(tabular_model(make_frozen_lake(SLIPPERY)),
                          monitor.q_table.argmax(axis=1), 100)
    stderr = math.sqrt(rate * (1 - rate) / evals.size)
    print(f'Q-network through nodes: greedy success {rate:.3f} ± {stderr:.3f} over '
          f'{evals.size} episodes, exact {exact:.3f}')
    assert evals.size == 500 and rate >= 0.70 and exact >= 0.70
    assert abs(rate - exact) < 4 * stderr


def test_a_model_latched_by_another_participant_is_never_planned_with(run_harness):
    """A forged model (every reward moved to state 1) latched before the agent starts, and
    the agent up before the env: the agent keeps models by the participant that latched
    them, and plans with the one of the env it binds."""
    ns = '/forged_model'
    monitor = run_harness.monitor(ns)
    real = tabular_model(make_frozen_lake(DETERMINISTIC))
    forged = TabularModel(real.transition, np.zeros_like(real.reward), real.terminal,
                          real.start)
    forged.reward[:, :, 1] = 1.0
    rogue = monitor.create_publisher(Float64MultiArray, f'{ns}/{contract.TOPIC_MODEL}',
                                     contract.LATCHED_QOS)
    rogue.publish(encode_model(forged))
    agent = run_harness.start_agent(namespace=ns, parameters={
        'algorithm': 'value_iteration', 'discount': 0.9, 'reward_convention': 'survey',
        'mode': 'eval'})
    assert monitor.spin_until(lambda: 'model received' in run_harness.log(agent), 30), \
        run_harness.log(agent)                      # the forged one, before any env
    run_harness.start_env(namespace=ns, parameters={'is_slippery': False})
    assert monitor.spin_until(lambda: len(monitor.evaluation_episodes()) >= 5
                              and monitor.q_table is not None, 60)
    want = ValueIteration(ValueIterationConfig(discount=0.9, reward_convention='survey')).plan(
        real)
    assert np.allclose(monitor.q_table, want.q, atol=1e-9)
    assert all(e['return'] == 1.0 and e['length'] == 6
               for e in monitor.evaluation_episodes()[:5])
    assert run_harness.log(agent).count('model received') == 2
