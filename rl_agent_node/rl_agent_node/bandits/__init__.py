"""Multi-armed bandit strategies (pure; no ROS): the survey's section 1.2 and two beyond it.

``STRATEGIES`` maps a name to ``(config class, strategy class)``; every strategy class is built
as ``cls(config, n_arms, rng, block=1)`` where ``rng`` is one generator (one run, as in the
agent node) or a sequence of them (one run each, as in the experiments).
"""
from __future__ import annotations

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


def make_strategy(name: str, n_arms: int, rng, block: int = 1, **parameters):
    """A strategy by name with its validated config (``ConfigError`` names a bad parameter)."""
    config_cls, cls = STRATEGIES[name]
    return cls(config_cls(**parameters), n_arms, rng, block=block)
