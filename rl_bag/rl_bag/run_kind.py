"""What kind of run a bag holds: which env (FrozenLake, a bandit, ...) and which agent.

Told from the bag alone: the env's latched description (``env_id``), the agent node's
``algorithm`` parameter in the run metadata, and which topics were recorded (only a bandit env
publishes ``regret`` and ``arm_values``).
"""
from __future__ import annotations

from dataclasses import dataclass

from rl_bag.run_data import ARM_VALUES, REGRET, Run, parameters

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
    params = parameters(run)
    prefix = run.namespace.rstrip('/') + '/'
    candidates = [p for node, p in sorted(params.items())
                  if node.startswith(prefix) and 'algorithm' in p]
    agents = [p for node, p in sorted(params.items())
              if node.startswith(prefix) and node.endswith('agent_node') and 'algorithm' in p]
    chosen = agents or candidates
    return str(chosen[0]['algorithm']) if chosen else ''


def detect(run: Run) -> RunKind:
    env_id = str(run.description.get('env_id', '') or '')
    if env_id.startswith('Bandit') or run.topic(REGRET) or run.topic(ARM_VALUES):
        env = BANDIT
    elif env_id.startswith('FrozenLake'):
        env = FROZEN_LAKE
    else:
        env = OTHER
    return RunKind(env, env_id, agent_algorithm(run))
