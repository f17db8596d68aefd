"""Gymnasium envs through the generic path of the env node, with our own agent node: tabular
Q-learning on CliffWalking and Taxi learns a policy within 1% of the optimum (exact values on
the env's latched model), and a tabular agent refuses a Box observation naming it."""
import numpy as np
import pytest

from rl_agent_node.planning import evaluate_policy, greedy, planning_problem
from rl_env_node.envs import gym_env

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
    ('CliffWalking-v1', 4, 300, 0.98, 0.01),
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
