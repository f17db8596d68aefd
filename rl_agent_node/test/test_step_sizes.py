"""The step-size schedules and the batch rule, checked against sequences computed by hand."""
import numpy as np
import pytest

from rl_agent_node import checkpoints
from rl_agent_node.q_learning import QLearning, QLearningConfig
from rl_agent_node.tabular import apply_in_row_order
from rl_core import checkpoint
from rl_core.batches import Transitions
from rl_core.config import ConfigError

from one_row import end_one_episode


def make(**kw):
    return QLearning(QLearningConfig(**kw), 3, 2, np.random.default_rng(0))


def terminal_update(agent, reward, state=0, action=0):
    """A terminal step: the target is the reward, so Q follows alpha alone."""
    agent.learn(Transitions.of(0, state, action, reward, 2, True))
    return float(agent.q[state, action])


def test_constant_schedule_by_hand():
    agent = make(learning_rate=0.5)
    # 0 + 0.5 (1 - 0) = 0.5; 0.5 + 0.5 (0 - 0.5) = 0.25; 0.25 + 0.5 (1 - 0.25) = 0.625
    assert [terminal_update(agent, r) for r in (1, 0, 1)] == [0.5, 0.25, 0.625]
    end_one_episode(agent)
    assert agent.learning_rate == 0.5          # episodes do not change a constant alpha


def test_decay_schedule_by_hand_decays_per_episode_to_its_floor():
    agent = make(learning_rate=0.5, learning_rate_schedule='decay', learning_rate_decay=0.5,
                 learning_rate_min=0.1)
    assert terminal_update(agent, 1) == 0.5                    # alpha 0.5
    end_one_episode(agent)                                        # alpha 0.25
    assert terminal_update(agent, 1) == pytest.approx(0.625)   # 0.5 + 0.25 (1 - 0.5)
    end_one_episode(agent)                                        # alpha 0.125
    end_one_episode(agent)                                        # 0.0625, floored at 0.1
    assert agent.learning_rate == 0.1
    assert terminal_update(agent, 0) == pytest.approx(0.5625)  # 0.625 - 0.1 x 0.625


def test_visits_schedule_with_exponent_one_is_the_sample_mean():
    agent = make(learning_rate_schedule='visits', learning_rate_exponent=1.0,
                 learning_rate_min=0.0)
    # alpha_n = 1/n: Q_n is the mean of the first n targets
    assert [terminal_update(agent, r) for r in (1, 0, 1, 1)] == \
        pytest.approx([1.0, 0.5, 2 / 3, 0.75])


def test_visits_schedule_polynomial_by_hand_and_counts_per_entry():
    agent = make(learning_rate_schedule='visits', learning_rate_exponent=0.8,
                 learning_rate_min=0.0)
    q1 = terminal_update(agent, 1)                       # alpha 1: 1
    other = terminal_update(agent, 1, state=1)           # another entry: its own first visit
    q2 = terminal_update(agent, 0)                       # alpha 2^-0.8 = 0.574349...
    q3 = terminal_update(agent, 1)                       # alpha 3^-0.8 = 0.415244...
    assert (q1, other) == (1.0, 1.0)
    assert q2 == pytest.approx(1 - 0.5743491775)
    assert q3 == pytest.approx(0.4256508225 + 0.4152436465 * (1 - 0.4256508225))
    assert agent.visits[0, 0] == 3 and agent.visits[1, 0] == 1


def test_visits_schedule_is_floored():
    agent = make(learning_rate_schedule='visits', learning_rate_exponent=1.0,
                 learning_rate_min=0.3)
    # alphas 1, 1/2, 1/3, then 1/4 -> 0.3
    values = [terminal_update(agent, r) for r in (1, 0, 0, 1)]
    assert values == pytest.approx([1.0, 0.5, 1 / 3, 1 / 3 + 0.3 * (1 - 1 / 3)])


def test_schedule_parameters_are_validated():
    for field, value in (('learning_rate_exponent', 0.5), ('learning_rate_exponent', 1.2),
                         ('learning_rate_schedule', 'adam'), ('learning_rate_min', -0.1)):
        with pytest.raises(ConfigError) as err:
            QLearningConfig(**{field: value})
        assert err.value.name == field


# --- the batch rule: targets from the table before the batch, rows applied in row order ----

def duplicate_batch():
    """Rows 0 and 2 update Q(0, 0) and bootstrap from state 1, row 1 updates Q(1, 1) on the way:
    the rule takes both targets from the table before the batch."""
    return Transitions.of([0, 1, 2], [0, 1, 0], [0, 1, 0], [0.0, 0.0, 1.0], [1, 2, 1],
                          [False, True, False])


def prepared(**kw):
    agent = make(discount=0.5, **kw)
    agent.q[1] = [2.0, 4.0]
    return agent


@pytest.mark.parametrize('schedule', [
    dict(learning_rate=0.5),
    dict(learning_rate=0.5, learning_rate_schedule='decay', learning_rate_decay=0.9),
])
def test_batch_rule_with_a_fixed_alpha(schedule):
    agent = prepared(**schedule)
    targets = agent.learn(duplicate_batch())
    # Targets before the batch: 0 + 0.5 max(2, 4) = 2, terminal 0, 1 + 0.5 x 4 = 3 (not
    # 1 + 0.5 x max(2, 2), the table after row 1).
    assert targets.tolist() == [2.0, 0.0, 3.0]
    # Q(0,0): 0 -> 0 + 0.5 (2 - 0) = 1 -> 1 + 0.5 (3 - 1) = 2; Q(1,1): 4 + 0.5 (0 - 4) = 2
    assert agent.q[0, 0] == 2.0 and agent.q[1, 1] == 2.0
    assert agent.visits[0, 0] == 2 and agent.visits[1, 1] == 1


def test_batch_rule_with_visit_counts_numbers_the_duplicates_in_row_order():
    agent = prepared(learning_rate_schedule='visits', learning_rate_exponent=1.0,
                     learning_rate_min=0.0)
    agent.learn(duplicate_batch())
    # Q(0,0): first visit alpha 1 -> 2, second alpha 1/2 -> 2 + (3 - 2) / 2 = 2.5;
    # Q(1,1): its first visit, alpha 1 -> 0
    assert agent.q[0, 0] == pytest.approx(2.5) and agent.q[1, 1] == 0.0
    agent.learn(duplicate_batch())
    # Now alphas 1/3 and 1/4 on Q(0,0); targets 0 + 0.5 max(2, 0) = 1 and 1 + 1 = 2:
    # 2.5 + (1 - 2.5) / 3 = 2, then 2 + (2 - 2) / 4 = 2; Q(1,1): alpha 1/2 -> 0
    assert agent.q[0, 0] == pytest.approx(2.0) and agent.q[1, 1] == 0.0
    assert agent.visits[0, 0] == 4


@pytest.mark.parametrize('schedule', [
    dict(learning_rate=0.3),
    dict(learning_rate=0.3, learning_rate_schedule='decay', learning_rate_decay=0.99),
    dict(learning_rate_schedule='visits', learning_rate_exponent=0.8, learning_rate_min=0.0),
    dict(learning_rate_schedule='visits', learning_rate_exponent=1.0, learning_rate_min=0.05),
])
def test_batched_updates_equal_row_by_row_updates_with_the_same_targets(schedule):
    """Many rows on few entries (the vectorised log-sum path) against a plain loop."""
    rng = np.random.default_rng(5)
    batched, looped = make(**schedule), make(**schedule)
    for _ in range(30):
        n = int(rng.integers(1, 60))
        batch = Transitions.of(np.arange(n), rng.integers(0, 3, n), rng.integers(0, 2, n),
                               rng.random(n), rng.integers(0, 3, n), rng.random(n) < 0.3)
        targets = batched.learn(batch)
        # the loop: the same targets (table before the batch), one row after the other
        ahead = looped.q.max(axis=1)[batch.next_states]
        want = batch.rewards + np.where(batch.terminated, 0.0, 0.99 * ahead)
        assert np.allclose(targets, want)
        for j in range(n):
            s, a = batch.states[j], batch.actions[j]
            looped.visits[s, a] += 1
            c = looped.config
            alpha = (max(c.learning_rate_min, looped.visits[s, a] ** -c.learning_rate_exponent)
                     if c.learning_rate_schedule == 'visits' else looped.learning_rate)
            looped.q[s, a] += alpha * (want[j] - looped.q[s, a])
        end_one_episode(batched)
        end_one_episode(looped)
        assert np.allclose(batched.q, looped.q, rtol=1e-12, atol=1e-12)
        assert np.array_equal(batched.visits, looped.visits)


def test_apply_in_row_order_with_alpha_one_keeps_the_last_target():
    table = np.zeros((1, 2))
    apply_in_row_order(table, np.array([1, 1, 1]), np.array([5.0, 7.0, 3.0]),
                       np.array([1.0, 0.5, 1.0]))
    assert table[0, 1] == 3.0


def test_schedule_state_is_in_the_checkpoint(tmp_path):
    agent = make(learning_rate=0.4, learning_rate_schedule='decay', learning_rate_decay=0.5)
    agent.learn(duplicate_batch())
    end_one_episode(agent)
    path = str(tmp_path / 'q.npz')
    checkpoints.save(path, checkpoints.AgentState(agent.kind), agent)
    other = make(learning_rate=0.4, learning_rate_schedule='decay', learning_rate_decay=0.5)
    other.load_state_dict(checkpoints.load(path)[1])
    assert other.learning_rate == 0.2 and np.array_equal(other.visits, agent.visits)
    values = checkpoint.load(path, 'agent')
    assert values['algorithm.learning_rate'] == 0.2 and values['algorithm.visits'][0, 0] == 2
