"""The batch rule of the tabular learners: targets from the table before the batch, rows
applied in row order, whatever the schedule; one row per batch is the textbook update."""
import numpy as np
import pytest

from rl_agent_node.q_learning import QLearning, QLearningConfig
from rl_agent_node.tabular import apply_in_row_order
from rl_core.batches import Transitions


def test_closed_form_equals_applying_the_rows_one_by_one():
    rng = np.random.default_rng(0)
    for trial in range(300):
        size, n = int(rng.integers(1, 6)), int(rng.integers(1, 80))
        table = rng.normal(size=size)
        index, targets = rng.integers(0, size, n), rng.normal(size=n)
        alphas = rng.choice([0.1, 0.5, 1.0, 0.999], size=n) if trial % 2 \
            else np.full(n, rng.uniform(0.01, 1.0))
        expected = table.copy()
        for j in range(n):
            expected[index[j]] += alphas[j] * (targets[j] - expected[index[j]])
        apply_in_row_order(table, index, targets, alphas)
        assert np.allclose(table, expected, rtol=1e-10, atol=1e-12)


def test_a_single_row_is_the_textbook_update_exactly():
    table = np.array([0.3, -1.2])
    apply_in_row_order(table, np.array([1]), np.array([2.0]), np.array([0.1]))
    assert table[1] == -1.2 + 0.1 * (2.0 - -1.2)


@pytest.mark.parametrize('schedule', ['constant', 'visits', 'decay'])
def test_batched_learning_matches_the_rule_written_out(schedule):
    config = QLearningConfig(learning_rate_schedule=schedule, learning_rate=0.3, discount=0.9,
                             learning_rate_decay=0.5, learning_rate_exponent=0.7)
    agent = QLearning(config, 4, 2, seed=1)
    q = agent.q.copy()
    visits = np.zeros((4, 2))
    alpha = 0.3
    rng = np.random.default_rng(2)
    for step in range(60):
        n = 9
        batch = Transitions.of(np.arange(n), rng.integers(0, 4, n), rng.integers(0, 2, n),
                               rng.normal(size=n), rng.integers(0, 4, n), rng.random(n) < 0.2)
        targets = batch.rewards + np.where(batch.terminated, 0.0,
                                           0.9 * q.max(axis=1)[batch.next_states])
        for j in range(n):
            s, a = batch.states[j], batch.actions[j]
            visits[s, a] += 1
            step_size = max(0.01, visits[s, a] ** -0.7) if schedule == 'visits' else alpha
            q[s, a] += step_size * (targets[j] - q[s, a])
        agent.learn(batch)
        if step % 10 == 9:
            agent.end_episodes(np.zeros(1, np.int64))
            if schedule == 'decay':
                alpha = max(0.01, alpha * 0.5)
        assert np.allclose(agent.q, q, rtol=1e-10, atol=1e-12)
    assert np.array_equal(agent.visits, visits)
