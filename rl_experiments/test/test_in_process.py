"""The in-process runs: reproducible for a seed, at one env or many, and learning."""
import numpy as np
import pytest

from rl_agent_node.convergence import ConvergenceConfig
from rl_agent_node.finite_horizon import greedy_value
from rl_agent_node.q_learning import QLearningConfig
from rl_env_node.envs.frozen_lake import FrozenLakeConfig, make_frozen_lake, tabular_model
from rl_experiments.in_process import run_in_process

CONFIG = QLearningConfig(epsilon_decay=0.998)


@pytest.mark.parametrize('num_envs', [1, 16])
def test_same_seed_same_run(num_envs):
    a = run_in_process(FrozenLakeConfig(), 4, 'q_learning', CONFIG, 4, 200, num_envs=num_envs)
    b = run_in_process(FrozenLakeConfig(), 4, 'q_learning', CONFIG, 4, 200, num_envs=num_envs)
    c = run_in_process(FrozenLakeConfig(), 5, 'q_learning', CONFIG, 4, 200, num_envs=num_envs)
    assert np.array_equal(a.algo.table(), b.algo.table()) and a.returns == b.returns
    assert not np.array_equal(a.algo.table(), c.algo.table())
    assert a.algo.episodes >= 200


def test_sixteen_envs_learn_slippery_4x4():
    # With the survey's constant alpha one seed in six ends this run off the optimum (see
    # docs/learning.md); this one is not picked for luck: five of the six are alike.
    model = tabular_model(make_frozen_lake(FrozenLakeConfig()))
    run = run_in_process(FrozenLakeConfig(), 0, 'q_learning', CONFIG, 0, 2000, num_envs=16,
                         checkpoint_every=500)
    assert greedy_value(model, run.algo.table(), 100) >= 0.70
    assert [e for e, _ in run.checkpoints] == [500, 1000, 1500, 2000]


# The demo's learner (docs/learning.md) and its stopping rule.
SETTLING = QLearningConfig(learning_rate_schedule='visits', learning_rate_exponent=0.51,
                           learning_rate_min=0.02, discount=0.995, initial_value=1.0,
                           epsilon_decay=0.9997)
RULE = ConvergenceConfig(stop_rule='converged', evaluate_every=100, stop_tolerance=0.01,
                         stop_patience=5, plateau_patience=100, min_train_episodes=1000)


def test_the_stopping_rule_ends_training_at_the_optimum_and_acts_with_the_kept_policy():
    model = tabular_model(make_frozen_lake(FrozenLakeConfig()))
    runs = [run_in_process(FrozenLakeConfig(), 3, 'q_learning', SETTLING, 3, 20000,
                           eval_episodes=200, num_envs=16, stop_config=RULE)
            for _ in range(2)]
    run = runs[0]
    core = run.algo_core
    rule = core.rule
    assert rule.decision.reason == 'converged' and rule.optimum == pytest.approx(0.7402, abs=1e-4)
    assert 1000 <= rule.last_episodes < 20000 and core.evaluating
    # The kept policy is the best one evaluated, within tolerance of the optimum, and is what
    # the agent acts with and publishes from then on.
    assert greedy_value(model, rule.best_table, 100) == rule.best_value >= 0.99 * rule.optimum
    assert np.array_equal(core.kept_policy, rule.best_table.argmax(axis=1))
    assert core.table() is rule.best_table
    # Decided by episodes only: the same seeds stop at the same point with the same policy.
    other = runs[1].algo_core.rule
    assert (other.last_episodes, other.best_episodes) == (rule.last_episodes, rule.best_episodes)
    assert np.array_equal(other.best_table, rule.best_table)
    # Back to training by hand: the learner's own table again, the rule's decision stands.
    core.set_mode('train')
    assert core.kept_policy is None and core.table() is not rule.best_table


def test_without_a_stopping_rule_nothing_is_evaluated():
    run = run_in_process(FrozenLakeConfig(), 3, 'q_learning', SETTLING, 3, 300, num_envs=16)
    assert run.algo_core.rule is None and run.algo_core.kept_policy is None
