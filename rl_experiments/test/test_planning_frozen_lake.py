"""Planning on FrozenLake's exact model: the survey's path, exact vs sampled success, and how
the planned policy compares with the best stationary and the time-dependent optimum."""
import math

import numpy as np
import pytest

from rl_agent_node.finite_horizon import (best_stationary_return, improve_stationary,
                                          optimal_return, policy_return)
from rl_agent_node.planning import (PolicyIteration, PolicyIterationConfig, ValueIteration,
                                    ValueIterationConfig)
from rl_agent_node.q_network import QNetworkConfig
from rl_agent_node.render import render_policy, render_values
from rl_experiments.in_process import run_in_process
from rl_experiments.plan import sample_success
from rl_env_node.envs.frozen_lake import (ACTION_NAMES, FrozenLakeConfig, make_frozen_lake,
                                          tabular_model)
from rl_msgs_py.model_codec import decode_model, encode_model


def frozen_lake(map_name='4x4', slippery=True, steps=100):
    config = FrozenLakeConfig(map_name=map_name, is_slippery=slippery, max_episode_steps=steps)
    return config, tabular_model(make_frozen_lake(config))


def plan(model, planner='vi', discount=0.999, convention='env'):
    if planner == 'vi':
        return ValueIteration(ValueIterationConfig(discount=discount,
                                                   reward_convention=convention)).plan(model)
    return PolicyIteration(PolicyIterationConfig(discount=discount,
                                                 reward_convention=convention)).plan(model)


@pytest.mark.parametrize('planner', ['vi', 'pi'])
@pytest.mark.parametrize('convention', ['env', 'survey'])
@pytest.mark.parametrize('discount', [0.9, 0.999])
def test_deterministic_4x4_path_is_the_surveys(planner, convention, discount):
    _, model = frozen_lake(slippery=False)
    policy = plan(model, planner, discount, convention).policy
    state, actions, visited = model.start, [], [model.start]
    while not model.terminal[state]:
        actions.append(ACTION_NAMES[policy[state]])
        state = int(np.argmax(model.transition[state, policy[state]]))
        visited.append(state)
    assert actions == ['DOWN', 'DOWN', 'RIGHT', 'DOWN', 'RIGHT', 'RIGHT']
    assert state == 15 and not {5, 7, 11, 12} & set(visited)


@pytest.mark.parametrize('map_name, steps, exact_value, optimum', [
    ('4x4', 100, 0.7402, 0.7442), ('8x8', 200, 0.8857, 0.9132)])
def test_planned_policy_exact_and_sampled_agree(map_name, steps, exact_value, optimum):
    config, model = frozen_lake(map_name, steps=steps)
    vi, pi = plan(model, 'vi'), plan(model, 'pi')
    assert np.array_equal(vi.policy, pi.policy)
    exact = policy_return(model, vi.policy, steps)
    sampled = sample_success(config, vi.policy, 10_000, seed=0)
    stderr = math.sqrt(exact * (1 - exact) / 10_000)
    print(f'{map_name}: exact {exact:.4f}, 10,000 episodes {sampled:.4f} ± {stderr:.4f}')
    assert abs(sampled - exact) < 4 * stderr
    assert exact == pytest.approx(exact_value, abs=5e-5)
    assert optimal_return(model, steps) == pytest.approx(optimum, abs=5e-5)


def test_on_4x4_the_planned_policy_is_the_best_stationary_policy():
    _, model = frozen_lake()
    policy = plan(model).policy
    best, best_policy = best_stationary_return(model, 100, incumbent=policy)
    assert best == pytest.approx(policy_return(model, policy, 100), abs=1e-12)
    assert best < optimal_return(model, 100)     # 0.7402 < 0.7442: only time helps more


def test_on_8x8_a_stationary_policy_beats_the_planned_one_within_200_steps():
    """The planned policy maximises the chance of EVER reaching the goal; within 200 steps a
    bolder stationary policy does better (0.8936 vs 0.8857), still below the 0.9132 that a
    policy knowing the steps left reaches."""
    _, model = frozen_lake('8x8', steps=200)
    policy = plan(model).policy
    planned = policy_return(model, policy, 200)
    local, _, switches = improve_stationary(model, policy, 200)
    best, best_policy = best_stationary_return(model, 200, incumbent=policy)
    print(f'8x8: planned {planned:.4f}, local search {local:.4f} ({switches} switches), '
          f'best stationary {best:.4f}, time-dependent {optimal_return(model, 200):.4f}')
    assert switches > 0 and best >= local > planned + 0.005
    assert best == pytest.approx(0.8936, abs=5e-5)
    assert best < optimal_return(model, 200)


def test_plan_from_the_wire_is_the_plan_from_the_env():
    _, model = frozen_lake('8x8', steps=200)
    here, there = plan(model), plan(decode_model(encode_model(model)))
    assert np.array_equal(here.q, there.q) and np.array_equal(here.policy, there.policy)


def test_survey_convention_prints_figure_9_style_grids():
    config, model = frozen_lake()
    p = plan(model, discount=0.9, convention='survey')
    grid = render_values(config.rows, p.values).splitlines()
    assert len(grid) == 4 and grid[1].split()[1] == '-1.000000' and grid[3].split()[3] == \
        '1.000000'
    assert 0 < p.values[0] < p.values[14] < 1
    assert render_policy(config.rows, p.policy) == '← ↑ ↑ ↑\n← H ← H\n↑ ↓ ← H\nH → ↓ G'


def test_q_network_learns_slippery_4x4_in_process():
    config, model = frozen_lake()
    run = run_in_process(config, 3, 'q_network',
                         QNetworkConfig(learning_rate=0.05, epsilon_decay=0.998), 3, 1500,
                         checkpoint_every=100)
    assert run.checkpoints[-1][1] >= 0.70
