"""A user's own Gymnasium env, registered on import: what the env node serves with
``env_id:=corridor_env:Corridor-v0`` (docs/your_env_your_learner.md).

A corridor of ``length`` cells: the agent starts at the left end, moves left (0) or right (1),
and gets reward 1 when it reaches the right end; observation: its cell and how far it has come
as a fraction (a Dict space: rows of two columns on the state topic).
"""
import gymnasium as gym
import numpy as np
from gymnasium import spaces


class Corridor(gym.Env):

    def __init__(self, length: int = 6):
        self.length = int(length)
        self.observation_space = spaces.Dict({
            'cell': spaces.Discrete(self.length),
            'progress': spaces.Box(0.0, 1.0, (1,), np.float32)})
        self.action_space = spaces.Discrete(2)

    def _obs(self):
        return {'cell': self.cell,
                'progress': np.array([self.cell / (self.length - 1)], dtype=np.float32)}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.cell = 0
        return self._obs(), {}

    def step(self, action):
        self.cell = int(np.clip(self.cell + (1 if action == 1 else -1), 0, self.length - 1))
        reached = self.cell == self.length - 1
        return self._obs(), float(reached), reached, False, {}


if 'Corridor-v0' not in gym.registry:
    gym.register('Corridor-v0', entry_point=Corridor, max_episode_steps=50)
