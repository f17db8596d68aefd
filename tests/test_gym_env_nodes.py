"""Gymnasium envs through the generic path of the env node, with our own agent node: tabular
Q-learning on CliffWalking and Taxi learns a policy within 1% of the optimum (exact values on
the env's latched model), and a tabular agent refuses a Box observation naming it."""
import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import rclpy
from std_msgs.msg import Int64MultiArray

from bag_helpers import run_training, terminated_episodes
from rl_agent_node.planning import evaluate_policy, greedy, planning_problem
from rl_env_node.env_node import EnvNode
from rl_env_node.envs import gym_env
from rl_msgs_py import codec, contract

DISCOUNT = 0.99


def start_values(env_id: str, q_table: np.ndarray) -> tuple[float, float]:
    """(exact expected discounted return of the greedy policy of ``q_table`` from the start
    distribution, the optimum's), on the env's own model."""
    env = gym_env.GymRows(env_id, 1)
    model = gym_env.model(env)
    problem = planning_problem(model)
    start = np.asarray(env.unwrapped.initial_state_distrib)
    greedy_value = start @ evaluate_policy(problem, greedy(q_table), DISCOUNT)
    values = np.zeros(model.n_states)
    for _ in range(10_000):   # value iteration to a fixed point
        q = problem.immediate + DISCOUNT * (problem.transition @ values)
        q[problem.terminal] = 0.0
        if np.abs(q.max(axis=1) - values).max() < 1e-12:
            break
        values = q.max(axis=1)
    return float(greedy_value), float(start @ values)


# Both envs are deterministic (learning rate 1 is exact); Taxi's 300 start states need
# exploration to go on (epsilon_min) for the greedy policy to be right in each.
@pytest.mark.parametrize('env_id, num_envs, episodes, decay, epsilon_min', [
    ('CliffWalking-v1', 16, 300, 0.98, 0.01),
    ('Taxi-v4', 32, 3000, 0.999, 0.3),
])
def test_q_learning_through_the_nodes_is_within_one_percent_of_the_optimum(
        run_harness, env_id, num_envs, episodes, decay, epsilon_min):
    namespace = '/' + env_id.split('-')[0].lower()
    run_harness.start_env(namespace=namespace, parameters={
        'env_id': env_id, 'num_envs': num_envs, 'seed': 1})
    agent = run_harness.start_agent(namespace=namespace, parameters={
        'seed': 1, 'train_episodes': episodes, 'discount': DISCOUNT, 'learning_rate': 1.0,
        'epsilon_decay': decay, 'epsilon_min': epsilon_min})
    monitor = run_harness.monitor(namespace)
    assert monitor.spin_until(lambda: monitor.evaluation_episodes()
                              and monitor.q_table is not None, 300), agent.log()
    assert monitor.description['env_spec']['id'] == env_id and monitor.description['model']
    value, optimum = start_values(env_id, monitor.q_table)
    print(f'{env_id}: greedy {value:.4f}, optimum {optimum:.4f}')
    assert abs(value - optimum) <= 0.01 * abs(optimum)


def test_a_tabular_agent_refuses_a_box_observation_naming_it(run_harness):
    run_harness.start_env(namespace='/cartpole', parameters={'env_id': 'CartPole-v1'})
    agent = run_harness.start_agent(namespace='/cartpole', parameters={'seed': 1})
    monitor = run_harness.monitor('/cartpole')
    assert monitor.spin_until(lambda: 'Box(float32, [4]) observations' in agent.log(), 60), \
        agent.log()
    assert 'tabular algorithms need Discrete' in agent.log()


@pytest.fixture
def env_node_of(ros_domain):
    """``env_node_of(env_id)``: an env node in this process serving two envs, started."""
    nodes = []

    def make(env_id: str) -> EnvNode:
        rclpy.init(args=['--ros-args', '-p', f'env_id:={env_id}', '-p', 'num_envs:=2'])
        nodes.append(EnvNode())
        nodes[-1].publish(nodes[-1].server.start())
        return nodes[-1]
    yield make
    for node in nodes:
        node.destroy_node()
    rclpy.try_shutdown()


@pytest.fixture
def pendulum_node(env_node_of):
    return env_node_of('Pendulum-v1')


def test_a_users_env_is_served_by_its_module_id(env_node_of, monkeypatch):
    """toy_registered_env registers ToyCounter-v0 (a Dict observation) on import."""
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parents[1] / 'rl_env_node'
                                    / 'test'))
    node = env_node_of('toy_registered_env:ToyCounter-v0')
    d = node.description
    assert d['env_spec']['id'] == 'ToyCounter-v0' and d['observation_space']['type'] == 'Dict'
    assert d['observation_fields'] == ['observation_count', 'observation_noise_0',
                                       'observation_noise_1']
    assert d['fields']['state'][3:] == ['observation_0', 'observation_1', 'observation_2']
    node.on_action(codec.encode_action_raw(codec.make_action_batch(
        [0, 1], 0, 0, [2, 1], node.run_id)))
    assert node.server.counters['accepted'] == 2
    assert node.server.observation[:, 0].tolist() == [2.0, 1.0]   # the counts


def test_a_box_action_env_steps_continuous_actions_and_refuses_integer_ones(pendulum_node):
    node, server = pendulum_node, pendulum_node.server
    assert node.description['action_topic'] == contract.TOPIC_CONTINUOUS_ACTION
    assert codec.run_version(node.description) == 3
    node.on_action(codec.encode_continuous_action_raw(codec.make_action_batch(
        [0, 1], 0, 0, [[1.5], [-0.25]], node.run_id)))
    assert server.counters['accepted'] == 2 and server.step_id.tolist() == [1, 1]
    node.on_action(codec.encode_continuous_action_raw(codec.make_action_batch(
        [0], 0, 1, [[3.0]], node.run_id)))                 # beyond the Box's high of 2
    assert server.counters['rejected_out_of_range'] == 1
    node.on_integer_action(Int64MultiArray())              # what a v2 agent sends
    assert server.counters['rejected_malformed'] == 1
    node.publish_diagnostics()                             # names the topic to use


def test_a_cliff_walking_run_is_recorded_and_analysed_with_its_goal(run_harness, tmp_path):
    """CliffWalking's only termination is its goal: the analysis and the agent count the
    terminated episodes (every return is below 0)."""
    bag = tmp_path / 'cliff'
    recorder, env, agent, monitor = run_training(
        run_harness, bag, episodes=40,
        env_parameters={'env_id': 'CliffWalking-v1', 'max_episode_steps': 100})
    assert monitor.spin_until(lambda: len(monitor.evaluation_episodes()) >= 5, 120), \
        agent.log()
    for proc in (agent, env):
        assert proc.stop() == 0
    assert recorder.stop() == 0, run_harness.log(recorder)
    out = tmp_path / 'analysis'
    result = subprocess.run([sys.executable, '-m', 'rl_bag.bag_cli', 'analyze', str(bag), '-o',
                             str(out)], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    summary = (out / 'summary.txt').read_text()
    assert 'Run kind:             CliffWalking-v1' in summary
    assert (out / 'learning_curve.png').read_bytes()[:4] == b'\x89PNG'
    rows = list(csv.DictReader((out / 'episodes.csv').open()))
    assert len(rows) >= 45
    ended = terminated_episodes(bag)
    reached = [int((int(r['env_index']), int(r['episode_id'])) in ended) for r in rows]
    assert [int(r['success']) for r in rows] == reached
    evaluation = [k for k, r in zip(reached, rows) if r['mode'] == 'eval']
    p = np.mean(evaluation)
    assert (f'Success rate:         {p:.3f} ± {np.sqrt(p * (1 - p) / len(evaluation)):.3f} '
            f'over all {len(evaluation)} evaluation episodes ({sum(evaluation)} reached the '
            'goal') in summary
    # The agent's own running rate counts the same: its last evaluation row, over the
    # evaluation episodes so far (fewer than its window of 100).
    assert float(rows[-1]['success_rate']) == pytest.approx(p)
