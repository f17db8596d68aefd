"""The stopping rule's decisions on scripted sequences of exact greedy values."""
import numpy as np
import pytest

from rl_agent_node.convergence import ConvergenceConfig, ConvergenceRule, stop_point
from rl_core.config import ConfigError

OPTIMUM = 0.8


def rule(budget=0, **kw):
    kw.setdefault('stop_rule', 'converged')
    kw.setdefault('evaluate_every', 100)
    kw.setdefault('min_train_episodes', 0)
    return ConvergenceRule(ConvergenceConfig(**kw), OPTIMUM, budget)


def feed(r, values, start=1):
    """Observes values at 100, 200, ... episodes; returns the decisions."""
    return [r.observe(100 * (start + i), v, np.full((2, 2), v)) for i, v in enumerate(values)]


def first_stop(decisions):
    return next(((i, d.reason) for i, d in enumerate(decisions) if d.stop), None)


def test_a_lucky_spike_does_not_stop_it():
    r = rule(stop_patience=3, plateau_patience=0)
    # within tolerance (>= 0.792) twice in a row, then a drop: no three in a row
    decisions = feed(r, [0.1, 0.5, 0.80, 0.79, 0.3, 0.8, 0.795, 0.6, 0.8])
    assert first_stop(decisions) is None
    assert r.best_value == 0.8 and r.best_episodes == 300     # the first of the equal best


def test_patience_in_a_row_within_tolerance_converges():
    r = rule(stop_patience=3, plateau_patience=0)
    decisions = feed(r, [0.1, 0.5, 0.795, 0.8, 0.793, 0.2])
    assert first_stop(decisions) == (4, 'converged')
    assert r.threshold == pytest.approx(0.792)
    # sticky: the drop after the stop is not taken in, the best stays
    assert decisions[5].stop and r.last_value == 0.793 and r.best_value == 0.8


def test_not_before_min_train_episodes():
    r = rule(stop_patience=2, min_train_episodes=500)
    decisions = feed(r, [0.8] * 6)
    assert first_stop(decisions) == (4, 'converged')      # at 500 episodes


def test_a_plateau_stops_a_learner_that_never_settles_and_keeps_its_best():
    r = rule(stop_patience=3, plateau_patience=5, plateau_delta=0.01)
    swinging = [0.2, 0.6, 0.79, 0.5, 0.785, 0.7, 0.795, 0.6, 0.7, 0.55, 0.8, 0.7]
    decisions = feed(r, swinging)
    # no new best by more than 0.01 after 0.79 (index 2) for 5 evaluations: stop at index 7
    # (0.795 and 0.8 are within 0.01 of it, so they are no progress, but 0.795 is kept)
    assert first_stop(decisions) == (7, 'plateau')
    assert r.best_value == 0.795 and r.best_episodes == 700
    assert np.array_equal(r.best_table, np.full((2, 2), 0.795))
    assert r.last_value == 0.6


def test_steady_progress_is_no_plateau():
    r = rule(stop_patience=3, plateau_patience=3, plateau_delta=0.01)
    assert first_stop(feed(r, np.linspace(0.0, 0.7, 30))) is None


def test_the_budget_stops_it():
    r = rule(stop_patience=3, plateau_patience=0, budget=450)
    decisions = feed(r, [0.1, 0.2, 0.3, 0.4, 0.5])
    assert first_stop(decisions) == (4, 'budget')
    assert r.best_value == 0.5


def test_stop_rule_none_only_stops_at_the_budget_but_keeps_the_best():
    r = rule(stop_rule='none', stop_patience=1, plateau_patience=1, budget=600)
    decisions = feed(r, [0.8, 0.8, 0.7, 0.1, 0.1, 0.1])
    assert first_stop(decisions) == (5, 'budget')
    assert r.best_value == 0.8 and r.best_episodes == 100


def test_unknown_optimum_stops_only_by_plateau_or_budget():
    r = ConvergenceRule(ConvergenceConfig(stop_rule='converged', min_train_episodes=0,
                                          stop_patience=1, plateau_patience=4), None)
    decisions = feed(r, [0.5, 0.9, 0.9, 0.9, 0.9, 0.9])
    assert first_stop(decisions) == (5, 'plateau') and r.threshold is None


def test_a_noisy_learner_near_the_optimum_converges_and_a_noisy_one_far_below_does_not():
    """Within tolerance 90% of the time: converges soon; 30%: five in a row is rare, the
    plateau test stops it instead (it never reaches the optimum, so it has no new best)."""
    rng = np.random.default_rng(0)
    near = np.where(rng.random(200) < 0.9, OPTIMUM, 0.6)
    far = np.where(rng.random(200) < 0.3, 0.795, 0.6)
    r_near, r_far = rule(stop_patience=5), rule(stop_patience=5, plateau_patience=60)
    stop_near, stop_far = first_stop(feed(r_near, near)), first_stop(feed(r_far, far))
    assert stop_near[1] == 'converged' and stop_near[0] < 30
    assert stop_far[1] == 'plateau'


def test_decisions_depend_only_on_the_observations():
    values = np.random.default_rng(4).random(80)
    a, b = rule(stop_patience=2), rule(stop_patience=2)
    assert feed(a, values) == feed(b, values)


def test_due_counts_crossed_multiples():
    r = rule(evaluate_every=100)
    assert not r.due(99) and r.due(100) and r.due(131)
    r.observe(131, 0.1)
    assert not r.due(199) and r.due(230)
    with pytest.raises(ValueError, match='went back'):
        r.observe(120, 0.1)


def test_state_round_trip():
    r = rule(stop_patience=4, plateau_patience=10)
    feed(r, [0.1, 0.79, 0.8, 0.3])
    other = rule(stop_patience=4, plateau_patience=10)
    other.load_state_dict(r.state_dict())
    rest = [0.8, 0.8, 0.8, 0.8, 0.8]
    assert feed(other, rest, start=5) == feed(r, rest, start=5)
    assert np.array_equal(other.best_table, r.best_table)


def test_replaying_checkpoints_finds_the_stop():
    checkpoints = [(100 * (i + 1), v) for i, v in enumerate([0.1, 0.8, 0.8, 0.8, 0.8])]
    r, index = stop_point(ConvergenceConfig(stop_rule='converged', stop_patience=3,
                                            min_train_episodes=0), OPTIMUM, checkpoints)
    assert index == 3 and r.decision.reason == 'converged' and r.best_episodes == 200


def test_config_is_validated():
    with pytest.raises(ConfigError) as err:
        ConvergenceRule(ConvergenceConfig(min_train_episodes=5000), OPTIMUM, budget=1000)
    assert err.value.name == 'train_episodes'
    with pytest.raises(ConfigError) as err:
        ConvergenceConfig(stop_rule='whenever')
    assert err.value.name == 'stop_rule'
