"""Stable-Baselines3 on an env node: a Gymnasium vector env as SB3's ``VecEnv``.

    from stable_baselines3 import PPO
    from rl_gym.sb3 import Sb3VecEnv
    envs = Sb3VecEnv(gym.make_vec('rl_ros2/RosEnv-v0', num_envs=8, namespace='/lab1'))
    PPO('MlpPolicy', envs).learn(100_000)

Any Gymnasium vector env with same-step autoreset is taken (RosVectorEnv; in process,
``gym.make_vec(id, vectorization_mode='sync', vector_kwargs={'autoreset_mode':
AutoresetMode.SAME_STEP})``): SB3's own convention is the same, an ended env's next episode
already begun, its final observation in ``infos[i]['terminal_observation']`` and
``infos[i]['TimeLimit.truncated']`` for a truncation.

Stable-Baselines3 (and PyTorch) are an optional extra: ``scripts/ros_env.sh pip install -r
requirements-sb3.txt -c constraints.txt``.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode

try:
    from stable_baselines3.common.vec_env import VecEnv
except ImportError as exc:   # the optional extra is missing
    raise ImportError('rl_gym.sb3 needs Stable-Baselines3: scripts/ros_env.sh pip install -r '
                      'requirements-sb3.txt -c constraints.txt') from exc


class Sb3VecEnv(VecEnv):
    """``envs`` (a Gymnasium VectorEnv with same-step autoreset) behind SB3's VecEnv API."""

    def __init__(self, envs):
        mode = envs.metadata.get('autoreset_mode')
        if mode is not AutoresetMode.SAME_STEP:
            raise ValueError(f'Sb3VecEnv needs a vector env with same-step autoreset (SB3\'s '
                             f'own convention), {envs} has {mode}')
        self.envs = envs
        super().__init__(envs.num_envs, envs.single_observation_space, envs.single_action_space)
        self._actions = None

    def reset(self):
        seed = self._seeds[0] if self._seeds and self._seeds[0] is not None else None
        options = self._options[0] if self._options else None
        obs, info = self.envs.reset(seed=seed, options=options or None)
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        obs, reward, terminated, truncated, info = self.envs.step(self._actions)
        dones = np.logical_or(terminated, truncated)
        infos: list[dict[str, Any]] = [
            {'TimeLimit.truncated': bool(truncated[i] and not terminated[i])}
            for i in range(self.num_envs)]
        if dones.any():
            final = info['final_obs']
            for i in np.flatnonzero(dones):
                infos[i]['terminal_observation'] = final[i]
        return obs, np.asarray(reward, dtype=np.float32), dones, infos

    def close(self) -> None:
        self.envs.close()

    # --- per-env access: one vector env behind all rows --------------------------------------

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self.envs, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self.envs, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs):
        raise NotImplementedError(f'{type(self.envs).__name__} has no per-env {method_name}()')

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]
