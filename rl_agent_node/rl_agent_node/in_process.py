"""The agent-env loop without ROS, in the same order of random draws as the two nodes.

The env node seeds the first reset with its seed and never again; the agent node draws from
one generator seeded with its seed, in select_action / update / end_episode order. Running this
loop with the same seeds therefore reproduces a run through the nodes exactly, which is what
lets experiments scale in-process and tests prove the two paths agree.
"""
from __future__ import annotations

import gymnasium as gym


def train(env: gym.Env, algo, episodes: int, seed: int, explore: bool = True,
          learn: bool = True) -> list[tuple[float, int]]:
    """Runs ``episodes`` episodes from a reset seeded with ``seed``; returns (return, length)
    per episode."""
    results = []
    state, _ = env.reset(seed=seed)
    for episode in range(episodes):
        if episode:
            state, _ = env.reset()
        total, length = 0.0, 0
        while True:
            action = algo.select_action(int(state), explore=explore)
            next_state, reward, terminated, truncated, _ = env.step(action)
            if learn:
                algo.update(int(state), action, float(reward), int(next_state), terminated)
            total += float(reward)
            length += 1
            state = next_state
            if terminated or truncated:
                break
        if learn:
            algo.end_episode()
        results.append((total, length))
    return results
