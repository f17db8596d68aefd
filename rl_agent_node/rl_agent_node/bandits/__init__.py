"""Multi-armed bandit strategies (pure; no ROS): the survey's section 1.2 and two beyond it.

``STRATEGIES`` maps a name to ``(config class, strategy class)``; every strategy class is built
as ``cls(config, n_arms, rng, block=1)`` where ``rng`` is one generator (one run, as in the
agent node) or a sequence of them (one run each, as in the experiments). For an env, build it
with :func:`build_strategy`, which first fits the config to the env's rewards (Thompson
sampling picks its posterior model by them) or refuses with :class:`RewardRangeError`.
"""
from __future__ import annotations

from rl_agent_node.bandits.base import RewardRangeError, range_text
from rl_agent_node.bandits.epsilon_greedy import (ConstantStep, ConstantStepConfig,
                                                  EpsilonGreedy, EpsilonGreedyConfig, Greedy,
                                                  GreedyConfig, OptimisticConfig,
                                                  OptimisticGreedy)
from rl_agent_node.bandits.thompson import ThompsonConfig, ThompsonSampling
from rl_agent_node.bandits.ucb import UCB1, UCB1Config, UCBHoeffding, UCBHoeffdingConfig

STRATEGIES = {
    cls.name: (config_cls, cls) for config_cls, cls in (
        (GreedyConfig, Greedy),
        (EpsilonGreedyConfig, EpsilonGreedy),
        (OptimisticConfig, OptimisticGreedy),
        (ConstantStepConfig, ConstantStep),
        (UCBHoeffdingConfig, UCBHoeffding),
        (UCB1Config, UCB1),
        (ThompsonConfig, ThompsonSampling),
    )
}


UNIT_RANGE = (0.0, 1.0)

__all__ = ['STRATEGIES', 'UNIT_RANGE', 'RewardRangeError', 'build_strategy', 'make_strategy',
           'range_text']


def build_strategy(name: str, config, n_arms: int, rng, reward_range=UNIT_RANGE,
                   block: int = 1):
    """Strategy ``name`` for an env paying in ``reward_range`` ([low, high], None: unbounded),
    its config fitted to those rewards; :class:`RewardRangeError` when it cannot serve them."""
    cls = STRATEGIES[name][1]
    return cls(cls.for_rewards(config, reward_range), n_arms, rng, block=block)


def make_strategy(name: str, n_arms: int, rng, block: int = 1, reward_range=UNIT_RANGE,
                  **parameters):
    """A strategy by name with its validated config (``ConfigError`` names a bad parameter)."""
    return build_strategy(name, STRATEGIES[name][0](**parameters), n_arms, rng, reward_range,
                          block)
