"""a3c_study's speed-up: paired by seed, over the seeds that reached the target in both."""
from rl_experiments.a3c_study import speed_ups, spread


def test_the_speed_up_is_paired_by_seed_and_shown_with_its_spread():
    base = {0: 50.0, 1: 14.0, 2: 69.0, 3: 30.0}          # W = 1: wall s by seed
    four = {0: 25.0, 1: 28.0, 2: 23.0}                    # W = 4: seed 3 did not reach it
    ups = speed_ups(base, four)
    assert ups == [2.0, 0.5, 3.0]
    assert spread(ups, '.2f') == '2.00 [0.50, 3.00]'    # the spread includes 1: no claim
    assert speed_ups(base, {}) == []
