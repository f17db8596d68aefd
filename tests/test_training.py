"""Env and agent as separate processes learn slippery FrozenLake through ROS topics only."""
import math
import time

import numpy as np
import pytest

from rl_agent_node.finite_horizon import optimal_return, policy_return
from rl_env_node.envs.frozen_lake import FrozenLakeConfig, make_frozen_lake, tabular_model
from ros_harness import TRAINING_PARAMS, in_process_q_table

from rl_runtime.run_launch import RunDescription, start_run as start_matched_run

MODEL = tabular_model(make_frozen_lake(FrozenLakeConfig()))
OPTIMUM = optimal_return(MODEL, 100)   # 0.744: no policy does better within 100 steps


def start_run(harness, namespace, seed, train_episodes, num_envs=1, **agent_params):
    harness.start_env(namespace=namespace, parameters={'seed': seed, 'num_envs': num_envs})
    harness.start_agent(namespace=namespace, parameters={
        'seed': seed, 'train_episodes': train_episodes, **TRAINING_PARAMS, **agent_params})
    return harness.monitor(namespace)


def test_agent_learns_slippery_4x4_to_near_optimal_greedy_success(run_harness):
    # 16 envs in every message: the same learning in a sixteenth of the round trips (one env
    # in lock-step is the run test_same_seed_same_q_table_and_namespaces_never_mix checks).
    envs = 16
    monitor = start_run(run_harness, '/learn', seed=2, train_episodes=1500, num_envs=envs)
    assert monitor.spin_until(lambda: len(monitor.training_episodes()) >= 1500, 600), \
        f'only {len(monitor.training_episodes())} training episodes'
    # The agent switched itself to greedy evaluation; count 1000 episodes that started after.
    assert monitor.spin_until(lambda: len(monitor.evaluation_episodes()) >= envs + 1000, 600)
    # The first envs may have started mid-switch.
    evals = monitor.evaluation_episodes()[envs:envs + 1000]
    assert all(e['epsilon'] == 0.0 for e in evals)
    rate = np.mean([e['return'] > 0 for e in evals])
    exact = policy_return(MODEL, monitor.q_table.argmax(axis=1), 100)
    stderr = math.sqrt(rate * (1 - rate) / len(evals))
    print(f'greedy success {rate:.3f} ± {stderr:.3f}, exact {exact:.3f}, optimum {OPTIMUM:.3f}')
    assert rate >= 0.70
    assert exact >= 0.70 and exact <= OPTIMUM + 1e-9
    # The measured rate agrees with the exact value of the same policy.
    assert abs(rate - exact) < 4 * stderr


def test_same_seed_same_q_table_and_namespaces_never_mix(run_harness):
    """Three runs side by side on one DDS domain: two with seed 7, one with seed 8."""
    monitors = {ns: start_run(run_harness, ns, seed, train_episodes=300, q_table_every=0)
                for ns, seed in (('/a', 7), ('/b', 7), ('/c', 8))}

    def final_tables():
        return all(m.q_tables_received >= 1 and len(m.training_episodes()) >= 300
                   for m in monitors.values())

    def spin_all():
        for m in monitors.values():
            m.spin_until(lambda: False, 0.02)
        return final_tables()

    deadline = time.monotonic() + 300
    while not spin_all() and time.monotonic() < deadline:
        pass
    assert final_tables(), {ns: (len(m.training_episodes()), m.q_tables_received)
                            for ns, m in monitors.items()}
    a, b, c = (monitors[ns] for ns in ('/a', '/b', '/c'))
    # Each run saw exactly its own episodes: ids are contiguous and nothing is doubled.
    for m in (a, b, c):
        ids = [e['episode_id'] for e in m.training_episodes()[:300]]
        assert ids == list(range(300))
    assert np.array_equal(a.q_table, b.q_table)
    assert [e['return'] for e in a.training_episodes()[:300]] == \
        [e['return'] for e in b.training_episodes()[:300]]
    assert not np.array_equal(a.q_table, c.q_table)
    # And the distributed run is exactly the in-process run with the same seed.
    assert np.array_equal(a.q_table, in_process_q_table(7, 300))


@pytest.mark.parametrize('lanes', [1, 2])
def test_sixteen_envs_through_the_nodes_are_the_in_process_run(run_harness, lanes):
    """One batch of 16 envs per message each way (with two lanes: 8 envs per message, the
    lanes taking turns): the Q-table through the nodes is exactly the in-process one for the
    same seeds."""
    namespace = f'/sixteen{lanes}'
    monitor = run_harness.monitor(namespace)
    # The episodes start once env, agent and this monitor are matched: 400 episodes of 16 envs
    # take well under a second, over before a late monitor would have matched.
    start_matched_run(run_harness.launch, monitor, RunDescription(
        namespace, {'seed': 9, 'num_envs': 16, 'lanes': lanes},
        {'seed': 9, 'train_episodes': 400, 'q_table_every': 0, **TRAINING_PARAMS}))
    assert monitor.spin_until(lambda: monitor.q_tables_received >= 1
                              and len(monitor.training_episodes()) >= 400, 300)
    assert monitor.spin_until(lambda: monitor.counter('env_node: action input', 'steps') > 0, 10)
    diagnostics = monitor.status('env_node: action input')
    assert np.array_equal(monitor.q_table,
                          in_process_q_table(9, 400, num_envs=16, lanes=lanes))
    # Every step of every message moved the whole lane.
    assert diagnostics['steps'] == 16 // lanes * diagnostics['stepped_batches']
    assert diagnostics['republished'] == 0
