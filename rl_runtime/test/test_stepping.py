"""How the tools read and print an agent's count of its env steps."""
from types import SimpleNamespace

from rl_runtime.stepping import Stepping


def test_a_count_is_read_from_the_agents_diagnostics_by_mode():
    values = {'train_steps': 5200, 'train_step_seconds': 4.0, 'evaluation_steps': 900,
              'evaluation_step_seconds': '0.500000'}
    assert Stepping.of(values, 'train') == Stepping(5200, 4.0)
    assert Stepping.of(values, 'eval') == Stepping(900, 0.5)
    assert Stepping.of({'actions': 3}, 'eval') is None     # an agent that does not count


def test_the_rate_is_the_steps_over_the_seconds_and_says_what_it_counts():
    assert Stepping(5200, 4.0).text() == '5200 env steps in 4.0 s of stepping, 1300 steps/s'
    assert Stepping(0, 0.0).per_second is None
    assert Stepping(0, 0.0).text() == '0 env steps in 0.0 s of stepping'
    assert Stepping(700, 5.0).since(Stepping(500, 4.0)).per_second == 200.0


def test_agents_stepping_side_by_side_count_all_steps_over_the_longest_seconds():
    both = Stepping.concurrent([Stepping(300, 2.0), Stepping(100, 4.0)])
    assert both == Stepping(400, 4.0) and both.per_second == 100.0
    assert Stepping.concurrent([]) == Stepping()


def test_an_agents_own_counter_in_this_process_reads_the_same():
    counter = SimpleNamespace(steps={'train': 600, 'eval': 0},
                              seconds={'train': 0.5, 'eval': 0.0})
    assert Stepping.of_counter(counter, 'train') == Stepping(600, 0.5)
    assert Stepping.of_counter(counter, 'eval').per_second is None


def test_a_progress_column_is_the_rounded_rate_or_a_dash():
    assert Stepping(1000, 0.4).rate_text(6) == '  2500'
    assert Stepping(5, 0.0).rate_text(3) == '  -'
