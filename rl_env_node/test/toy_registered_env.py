"""A user's env, registered on import: served through ``toy_registered_env:ToyCounter-v0``."""
import gymnasium as gym
import numpy as np
from gymnasium import spaces


class ToyCounter(gym.Env):
    """Counts up by the action (0, 1 or 2); terminates at ``goal``. Dict observation."""

    def __init__(self, goal: int = 5):
        self.goal = goal
        self.observation_space = spaces.Dict({'count': spaces.Discrete(goal + 3),
                                              'noise': spaces.Box(0, 1, (2,), np.float32)})
        self.action_space = spaces.Discrete(3)

    def _obs(self):
        return {'count': self.count, 'noise': self.np_random.random(2).astype(np.float32)}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.count = 0
        return self._obs(), {}

    def step(self, action):
        self.count += int(action)
        return self._obs(), 1.0, self.count >= self.goal, False, {}


if 'ToyCounter-v0' not in gym.registry:
    gym.register('ToyCounter-v0', entry_point=ToyCounter, max_episode_steps=8)


class ToyMover(gym.Env):
    """A point on a 5x5 grid moved by a MultiDiscrete action (dx, dy in -1..1); terminates at
    the far corner."""

    def __init__(self):
        self.observation_space = spaces.MultiDiscrete([5, 5])
        self.action_space = spaces.MultiDiscrete([3, 3], start=[-1, -1])

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.position = self.np_random.integers(0, 3, size=2)
        return self.position.copy(), {}

    def step(self, action):
        self.position = np.clip(self.position + np.asarray(action), 0, 4)
        return self.position.copy(), -1.0, bool((self.position == 4).all()), False, {}


if 'ToyMover-v0' not in gym.registry:
    gym.register('ToyMover-v0', entry_point=ToyMover, max_episode_steps=30)
