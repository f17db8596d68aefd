# PPO (rl_agent_node/ppo.py, a diagonal Gaussian policy, actions clipped to the bounds) on
# Pendulum-v1 across node processes, until the mean return of the last 100 training episodes
# reaches -200 (the usual solved mark; the env spec has no threshold). The learner's
# parameters are rl_experiments.deep_rl_study's preset for this env (the RL Baselines3 Zoo's
# tuned Pendulum PPO, with 4 envs and rewards scaled by 0.1). With env and agent seeds 0 it is
# the study's seed 0 (`deep_rl_study --env Pendulum-v1 --algorithm ppo --seeds 0`), step for
# step.
/**/env_node:
  ros__parameters:
    env_id: Pendulum-v1
    seed: 0
    num_envs: 4

/**/agent_node:
  ros__parameters:
    algorithm: ppo
    # The agent's generator is derived from its seed with the agent's tag, so the same seed
    # as the env's draws a different stream.
    seed: 0
    mode: train
    normalize_observations: true
    n_steps: 1024
    gae_lambda: 0.95
    discount: 0.9
    n_epochs: 10
    entropy_coef: 0.0
    learning_rate: 0.001
    clip_range: 0.2
    reward_scale: 0.1
    # The agent switches itself to greedy evaluation once it has solved the env (decided on
    # episodes only: a seeded run stops at the same episode every time), or at the budget.
    stats_window: 100
    train_until_solved: true
    solved_return: -200.0
    train_episodes: 5000
