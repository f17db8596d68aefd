"""Through the nodes, the visit-count step size settles on the optimum of slippery 4x4, the
agent's stopping rule ends training there by itself, and each run is the in-process run with
the same seeds."""
import numpy as np

from rl_agent_node.convergence import ConvergenceConfig
from rl_agent_node.finite_horizon import policy_return
from rl_agent_node.q_learning import QLearningConfig
from rl_env_node.envs.frozen_lake import FrozenLakeConfig, make_frozen_lake, tabular_model
from rl_experiments.in_process import run_in_process

MODEL = tabular_model(make_frozen_lake(FrozenLakeConfig()))
SEED, NUM_ENVS, EPISODES, EVERY = 2, 16, 4000, 500
VISITS = dict(learning_rate_schedule='visits', learning_rate_exponent=0.51,
              learning_rate_min=0.02, epsilon_decay=0.999)


def test_visit_count_schedule_settles_on_slippery_4x4_through_the_nodes(run_harness):
    run_harness.start_env(namespace='/settle', parameters={'seed': SEED, 'num_envs': NUM_ENVS})
    run_harness.start_agent(namespace='/settle', parameters={
        'seed': SEED, 'train_episodes': EPISODES, 'q_table_every': EVERY, **VISITS})
    monitor = run_harness.monitor('/settle')
    snapshots = []

    def collect():
        if monitor.q_tables_received > len(snapshots):
            snapshots.append(np.array(monitor.q_table))
        return len(monitor.training_episodes()) >= EPISODES and \
            len(monitor.evaluation_episodes()) > 0 and \
            len(snapshots) == monitor.q_tables_received

    assert monitor.spin_until(collect, 240), \
        f'{len(monitor.training_episodes())} training episodes, {len(snapshots)} snapshots'
    values = [policy_return(MODEL, q.argmax(axis=1), 100) for q in snapshots]
    print('exact greedy values of the snapshots:', ' '.join(f'{v:.4f}' for v in values))
    assert len(values) >= 3 and min(values[-3:]) >= 0.73     # the optimum is 0.7402
    # The same seeds in one process: the same final table, bit for bit.
    here = run_in_process(FrozenLakeConfig(), SEED, 'q_learning', QLearningConfig(**VISITS),
                          SEED, EPISODES, num_envs=NUM_ENVS)
    assert np.array_equal(snapshots[-1], here.algo.table())


def test_the_agent_stops_itself_where_the_in_process_run_stops(run_harness):
    """The stopping rule in the agent node: it evaluates its greedy policy exactly on the
    model from the wire, stops training by itself, and keeps the best policy: the same stop,
    the same kept table as in one process with the same seeds."""
    learner = dict(VISITS, discount=0.995, initial_value=1.0, epsilon_decay=0.9997)
    rule = dict(stop_rule='converged', evaluate_every=100, stop_patience=5,
                min_train_episodes=1000)
    run_harness.start_env(namespace='/stop', parameters={'seed': SEED, 'num_envs': NUM_ENVS})
    run_harness.start_agent(namespace='/stop', parameters={
        'seed': SEED, 'train_episodes': 20000, 'q_table_every': 0, **learner, **rule})
    monitor = run_harness.monitor('/stop')
    here = run_in_process(FrozenLakeConfig(), SEED, 'q_learning', QLearningConfig(**learner),
                          SEED, 20000, num_envs=NUM_ENVS,
                          stop_config=ConvergenceConfig(**rule)).algo_core.rule
    assert here.decision.reason == 'converged'

    def stopped():
        status = monitor.status(': env input')
        return len(monitor.evaluation_episodes()) > 0 and \
            status.get('evaluations') == here.evaluations
    assert monitor.spin_until(stopped, 240), (len(monitor.training_episodes()),
                                              monitor.status(': env input'))
    assert monitor.status(': env input')['best_episodes'] == here.best_episodes
    assert np.array_equal(monitor.q_table, here.best_table)
    assert policy_return(MODEL, monitor.q_table.argmax(axis=1), 100) >= 0.99 * 0.7402
