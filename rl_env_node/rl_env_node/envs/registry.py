"""The environments the env node can serve, by name."""
from __future__ import annotations

from rl_env_node.envs import frozen_lake

# name -> (config class, factory, description builder)
ENVIRONMENTS = {
    frozen_lake.ENV_ID: (frozen_lake.FrozenLakeConfig, frozen_lake.make_frozen_lake,
                         frozen_lake.describe),
}
