"""The environments the env node can serve, by name."""
from __future__ import annotations

from rl_env_node.envs import bandit, frozen_lake

# name -> (config class, factory, description builder)
ENVIRONMENTS = {
    frozen_lake.ENV_ID: (frozen_lake.FrozenLakeConfig, frozen_lake.make_frozen_lake,
                         frozen_lake.describe),
    bandit.ENV_ID: (bandit.BanditConfig, bandit.make_bandit, bandit.describe),
}

# name -> the per-step info topic its steps feed (a key of rl_msgs_py.contract.STEP_INFO_FIELDS,
# spelled here because this package's envs import no ROS; a test keeps the two in step).
STEP_INFO_TOPICS = {
    bandit.ENV_ID: 'regret',
}

# name -> model builder(env): the exact MDP of envs that have one, published for planners.
TABULAR_MODELS = {
    frozen_lake.ENV_ID: frozen_lake.tabular_model,
}
