"""The bandit demo refuses bad env and strategy parameters naming them, before it starts any
node (tests/test_bandit_cli.py runs it once for the exit status and message)."""
import pytest

from rl_bringup.bandit_demo import BanditDemo, parse_args
from rl_core.config import ConfigError


@pytest.mark.parametrize('args,name', [
    (['--env', 'probs=[0.2,1.5]', '--env', 'arms=2'], 'probs'),
    (['--env', 'arms=0'], 'arms'),
    (['--strategy', 'epsilon_greedy', '--agent', 'epsilon=-0.1'], 'epsilon'),
    (['--strategy', 'ucb_hoeffding', '--agent', 'p=0'], 'p'),
    (['--strategy', 'ucb1', '--agent', 'epsilon=0.1'], 'epsilon'),   # not UCB1's
    (['--strategy', 'ucb7'], 'strategy'),
])
def test_the_demo_refuses_bad_parameters_naming_them(args, name):
    with pytest.raises(ConfigError) as err:
        BanditDemo(parse_args(args))
    assert err.value.name == name


def test_good_parameters_are_taken():
    demo = BanditDemo(parse_args(['--env', 'arms=3', '--env', 'probs=[0.1,0.5,0.9]',
                                  '--strategy', 'ucb1']))
    assert demo.env_config.probs == (0.1, 0.5, 0.9) and demo.algorithm == 'ucb1'
