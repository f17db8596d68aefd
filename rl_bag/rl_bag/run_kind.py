"""What kind of run a bag holds: which env (FrozenLake, a bandit, ...) and which agent.

Told from the bag alone: the env's latched description (``env_id``), the agent node's
``algorithm`` parameter in the run metadata, and which topics were recorded (only a bandit env
publishes ``regret`` and ``arm_values``).
"""
from __future__ import annotations

from dataclasses import dataclass

from rl_bag.run_data import ARM_VALUES, REGRET, Run, node_with, parameters

FROZEN_LAKE, BANDIT, OTHER = 'frozenlake', 'bandit', 'other'
PLANNERS = ('value_iteration', 'policy_iteration')
ALGORITHM_NAMES = {'q_learning': 'Q-learning', 'q_network': 'Q-network',
                   'value_iteration': 'value iteration (planner)',
                   'policy_iteration': 'policy iteration (planner)'}


@dataclass(frozen=True)
class RunKind:
    env: str            # FROZEN_LAKE, BANDIT or OTHER
    env_id: str         # as the description names it ('' when the bag has none)
    algorithm: str      # the agent's algorithm parameter ('' when not recorded)

    @property
    def planner(self) -> bool:
        return self.algorithm in PLANNERS

    @property
    def label(self) -> str:
        env = self.env_id or {FROZEN_LAKE: 'FrozenLake', BANDIT: 'bandit'}.get(self.env,
                                                                               'unknown env')
        agent = ALGORITHM_NAMES.get(self.algorithm, self.algorithm) or \
            'agent algorithm not recorded'
        return f'{env}, {agent}'


def agent_algorithm(run: Run) -> str:
    """The ``algorithm`` parameter of the run's agent node ('' when not recorded)."""
    agent = node_with(parameters(run), run.namespace, 'algorithm', 'agent_node')
    return str(agent[1]['algorithm']) if agent else ''


def detect(run: Run) -> RunKind:
    env_id = str(run.description.get('env_id', '') or '')
    if env_id.startswith('Bandit') or run.topic(REGRET) or run.topic(ARM_VALUES):
        env = BANDIT
    elif env_id.startswith('FrozenLake'):
        env = FROZEN_LAKE
    else:
        env = OTHER
    return RunKind(env, env_id, agent_algorithm(run))
