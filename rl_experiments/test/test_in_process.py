"""The in-process runs: reproducible for a seed, at one env or many, and learning."""
import numpy as np
import pytest

from rl_agent_node.q_learning import QLearningConfig
from rl_env_node.envs.frozen_lake import FrozenLakeConfig, make_frozen_lake, tabular_model
from rl_experiments.in_process import greedy_value, run_in_process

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
