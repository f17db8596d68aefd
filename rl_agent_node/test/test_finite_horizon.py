import numpy as np
import pytest

from rl_agent_node.finite_horizon import optimal_return, policy_return
from rl_env_node.envs.frozen_lake import FrozenLakeConfig, make_frozen_lake, tabular_model


def model(**kw):
    return tabular_model(make_frozen_lake(FrozenLakeConfig(**kw)))


def test_slippery_probabilities_sum_to_one_with_shared_next_states():
    m = model()
    assert np.allclose(m.transition.sum(axis=2), 1.0)
    # From the start corner moving LEFT, two of the three outcomes stay in state 0.
    assert m.transition[0, 0, 0] == pytest.approx(2 / 3)
    assert set(np.flatnonzero(m.terminal)) == {5, 7, 11, 12, 15}


@pytest.mark.parametrize('kw,horizon,expected', [
    (dict(map_name='4x4'), 100, 0.744),
    (dict(map_name='8x8', max_episode_steps=200), 200, 0.913),
    (dict(map_name='4x4', is_slippery=False), 100, 1.0),
])
def test_optimum_by_dynamic_programming(kw, horizon, expected):
    assert optimal_return(model(**kw), horizon) == pytest.approx(expected, abs=5e-4)


def test_deterministic_map_needs_six_steps():
    m = model(is_slippery=False)
    assert optimal_return(m, 5) == 0.0
    assert optimal_return(m, 6) == 1.0


def test_any_policy_is_bounded_by_the_optimum_and_the_good_one_is_close():
    m = model()
    rng = np.random.default_rng(0)
    best = optimal_return(m, 100)
    for _ in range(20):
        assert policy_return(m, rng.integers(4, size=16), 100) <= best + 1e-12
    # The well-known stationary policy for slippery 4x4 (LEFT/UP hugging the walls).
    classic = np.array([0, 3, 3, 3, 0, 0, 0, 0, 3, 1, 0, 0, 0, 2, 1, 0])
    assert policy_return(m, classic, 100) == pytest.approx(0.74, abs=0.005)
