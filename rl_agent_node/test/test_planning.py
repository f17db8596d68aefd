"""Value and policy iteration on small exact models (no ROS, no env package)."""
import numpy as np
import pytest

from rl_agent_node import checkpoints
from rl_agent_node.finite_horizon import (best_stationary_return, improve_stationary,
                                          optimal_return, policy_return, stationary_returns)
from rl_agent_node.planning import (PlannedAgent, PolicyIteration, PolicyIterationConfig,
                                    ValueIteration, ValueIterationConfig, evaluate_policy,
                                    planning_problem)
from rl_agent_node.render import render_policy, render_q_table, render_values
from rl_core.batches import Transitions
from rl_core.config import ConfigError
from rl_core.tabular_model import TabularModel


def random_model(seed, n_states=9, n_actions=3, n_terminal=2):
    """A random MDP with absorbing terminal states and goal rewards on entering one of them."""
    rng = np.random.default_rng(seed)
    transition = rng.dirichlet(np.ones(n_states) * 0.3, size=(n_states, n_actions))
    terminal = np.zeros(n_states, dtype=bool)
    terminal[-n_terminal:] = True
    reward = np.zeros_like(transition)
    reward[:, :, -1] = 1.0                  # the last state is the goal
    reward[:, :, :-n_terminal] = rng.normal(0, 0.05, (n_states, n_actions,
                                                       n_states - n_terminal))
    for t in np.flatnonzero(terminal):
        transition[t] = 0.0
        transition[t, :, t] = 1.0
        reward[t] = 0.0
    return TabularModel(transition, reward, terminal, start=0)


@pytest.mark.parametrize('seed', range(5))
@pytest.mark.parametrize('convention', ['env', 'survey'])
@pytest.mark.parametrize('discount', [0.5, 0.9, 0.99])
def test_vi_utilities_solve_the_bellman_equations_of_its_greedy_policy(seed, convention,
                                                                       discount):
    model = random_model(seed)
    tol = 1e-10
    plan = ValueIteration(ValueIterationConfig(discount=discount, tolerance=tol,
                                               reward_convention=convention)).plan(model)
    assert plan.converged
    exact = evaluate_policy(planning_problem(model, convention), plan.policy, discount)
    # Stopping at tolerance tol leaves the greedy policy within 2 gamma tol / (1 - gamma).
    assert np.max(np.abs(exact - plan.values)) <= 2 * discount * tol / (1 - discount) + 1e-12
    pi = PolicyIteration(PolicyIterationConfig(discount=discount,
                                               reward_convention=convention)).plan(model)
    assert pi.converged
    assert np.array_equal(pi.policy, plan.policy)
    assert np.allclose(pi.values, exact, atol=1e-9)


def test_survey_convention_holds_terminal_rewards_as_utilities():
    model = random_model(0)
    plan = ValueIteration(ValueIterationConfig(discount=0.9,
                                               reward_convention='survey')).plan(model)
    assert plan.values[-1] == 1.0 and plan.values[-2] == -1.0
    env = ValueIteration(ValueIterationConfig(discount=0.9)).plan(model)
    assert env.values[-1] == 0.0 and env.values[-2] == 0.0


def test_value_iteration_reports_when_it_runs_out_of_sweeps():
    plan = ValueIteration(ValueIterationConfig(discount=0.99, max_iterations=3)).plan(
        random_model(1))
    assert not plan.converged and plan.iterations == 3


@pytest.mark.parametrize('cls, name, value', [
    (ValueIterationConfig, 'tolerance', 0.0), (ValueIterationConfig, 'tolerance', -1e-3),
    (ValueIterationConfig, 'discount', 1.01), (PolicyIterationConfig, 'discount', -0.1),
    (ValueIterationConfig, 'reward_convention', 'nice'),
    (PolicyIterationConfig, 'max_iterations', 0)])
def test_bad_planning_parameters_name_themselves(cls, name, value):
    with pytest.raises(ConfigError) as err:
        cls(**{name: value})
    assert err.value.name == name


def test_policy_iteration_refuses_a_singular_solve_at_discount_one():
    # Two states that loop forever under the first action: (I - T_pi) is singular.
    transition = np.zeros((3, 2, 3))
    transition[0, 0, 0] = transition[1, 0, 1] = 1.0
    transition[0, 1, 2] = transition[1, 1, 2] = 1.0
    transition[2, :, 2] = 1.0
    reward = np.zeros_like(transition)
    reward[:, 1, 2] = 1.0
    model = TabularModel(transition, reward, np.array([False, False, True]), 0)
    with pytest.raises(ConfigError) as err:
        PolicyIteration(PolicyIterationConfig(discount=1.0)).plan(model)
    assert err.value.name == 'discount'
    # Value iteration still converges, but at discount 1 looping forever ties with reaching
    # the goal (both are worth 1): the reason the demos plan with a discount just below 1.
    vi = ValueIteration(ValueIterationConfig(discount=1.0)).plan(model)
    assert vi.converged and vi.values[:2].tolist() == [1.0, 1.0]
    near = ValueIteration(ValueIterationConfig(discount=0.999)).plan(model)
    assert near.policy[:2].tolist() == [1, 1]


def test_planned_agent_acts_greedily_and_round_trips_its_plan(tmp_path):
    model = random_model(2)
    config = ValueIterationConfig(discount=0.9)
    agent = PlannedAgent(config, ValueIteration(config).plan(model))
    rows, states = np.zeros(9, np.int64), np.arange(9)
    assert agent.act(rows, states, explore=True).tolist() == agent.plan.policy.tolist()
    q = agent.table().copy()
    agent.learn(Transitions.of(0, 0, 0, 1.0, 1, False))       # a plan learns nothing
    assert np.array_equal(agent.table(), q) and agent.epsilon is None
    path = str(tmp_path / 'plan.npz')
    checkpoints.save(path, checkpoints.AgentState(agent.name), agent)
    other = PlannedAgent(config, ValueIteration(ValueIterationConfig(discount=0.5)).plan(model))
    other.load_state_dict(checkpoints.load(path)[1])
    assert np.array_equal(other.q, agent.q) and np.array_equal(other.policy, agent.policy)


def test_render_grids():
    rows = ['SF', 'HG']
    assert render_policy(rows, [2, 1, 0, 0]) == '→ ↓\nH G'
    assert render_values(rows, [0.5, 0.25, -1, 1], decimals=2) == ' 0.50  0.25\n-1.00  1.00'
    with pytest.raises(ValueError):
        render_values(rows, [0.0] * 3)


# --- the finite-horizon figures -------------------------------------------------------------

def brute_force_best(model, horizon):
    live = np.flatnonzero(~model.terminal)
    grids = np.array(np.meshgrid(*[range(model.n_actions)] * live.size, indexing='ij'))
    policies = np.zeros((grids[0].size, model.n_states), dtype=np.int64)
    policies[:, live] = grids.reshape(live.size, -1).T
    returns = stationary_returns(model, policies, horizon)
    return returns.max()


@pytest.mark.parametrize('seed', range(4))
def test_best_stationary_matches_brute_force_and_sits_below_the_optimum(seed):
    model = random_model(seed, n_states=8, n_actions=3)
    horizon = 6
    best, policy = best_stationary_return(model, horizon)
    assert best == pytest.approx(brute_force_best(model, horizon), abs=1e-12)
    assert policy_return(model, policy, horizon) == pytest.approx(best, abs=1e-12)
    assert best <= optimal_return(model, horizon) + 1e-12
    # And a local search from the best finds no single switch that helps.
    assert improve_stationary(model, policy, horizon)[2] == 0


def test_batched_returns_match_policy_return():
    model = random_model(3)
    rng = np.random.default_rng(0)
    policies = rng.integers(3, size=(5, 9))
    batched = stationary_returns(model, policies, 17)
    assert np.allclose(batched, [policy_return(model, p, 17) for p in policies], atol=1e-12)


def test_the_q_table_marks_terminal_states_instead_of_showing_their_untouched_values():
    q = np.array([[0.25, 0.5], [1.0, 1.0]])
    lines = render_q_table(q, ('LEFT', 'RIGHT'), terminal=np.array([False, True])).splitlines()
    assert lines[0].split() == ['state', 'LEFT', 'RIGHT']
    assert lines[1].split() == ['0', '0.2500', '0.5000']
    assert lines[2].split() == ['1', '(terminal)']
