"""The environments the env node can serve, by name, and what each offers."""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable

from rl_env_node.envs import bandit, frozen_lake, gym_env


@dataclass(frozen=True)
class EnvEntry:
    config_cls: type                       # its ValidatedConfig (the env node's parameters)
    make_vector: Callable                  # (config, num_envs) -> a vector env with step_rows
    describe: Callable                     # (config, env) -> the env part of the description
    model: Callable | None = None          # env -> its exact TabularModel (planners)
    # The per-step info topic its steps feed (a key of rl_msgs_py.contract.STEP_INFO_FIELDS,
    # spelled here because this package's envs import no ROS; a test keeps the two in step).
    info_topic: str | None = None
    has_arm_values: bool = False           # publishes theta for observers (bandits)


ENVIRONMENTS = {
    frozen_lake.ENV_ID: EnvEntry(frozen_lake.FrozenLakeConfig,
                                 frozen_lake.make_frozen_lake_vector, frozen_lake.describe,
                                 model=frozen_lake.tabular_model),
    bandit.ENV_ID: EnvEntry(bandit.BanditConfig, bandit.make_bandit_vector, bandit.describe,
                            info_topic='regret', has_arm_values=True),
}

# Any other id of Gymnasium's registry (and every ``module:`` id): the generic path.
GENERIC = EnvEntry(gym_env.GymConfig, None, gym_env.describe, model=gym_env.model)


def entry_for(env_id: str) -> EnvEntry:
    """How the env node serves ``env_id``: our vector env where we have one, else the generic
    path (ConfigError naming env_id when Gymnasium has no such env)."""
    if env_id in ENVIRONMENTS:
        return ENVIRONMENTS[env_id]
    gym_env.resolve(env_id)
    return replace(GENERIC, make_vector=lambda config, num_envs: gym_env.GymRows(
        env_id, num_envs, config.kwargs, config.max_episode_steps, config.vectorization))


# Kept for the tests of the single envs: name -> the info topic, name -> the model builder.
STEP_INFO_TOPICS = {name: e.info_topic for name, e in ENVIRONMENTS.items() if e.info_topic}
TABULAR_MODELS = {name: e.model for name, e in ENVIRONMENTS.items() if e.model}
