# PPO (rl_agent_node/ppo.py) on Acrobot-v1 across node processes, until the mean return of the
# last 100 training episodes reaches Gymnasium's threshold of -100. The learner's parameters
# are rl_experiments.deep_rl_study's preset for this env (the RL Baselines3 Zoo's tuned
# Acrobot PPO, with 8 envs and minibatches of 256). Env and agent seeds 0, those of the
# study's seed 0 (`deep_rl_study --env Acrobot-v1 --algorithm ppo --seeds 0`); the runs part
# at the first episode that ends while others go on: the env node sends a new episode's first
# state after the other rows, so the agent draws their actions in another order than the
# study's loop (rows 0..N-1).
/**/env_node:
  ros__parameters:
    env_id: Acrobot-v1
    seed: 0
    num_envs: 8

/**/agent_node:
  ros__parameters:
    algorithm: ppo
    # The agent's generator is derived from its seed with the agent's tag, so the same seed
    # as the env's draws a different stream.
    seed: 0
    mode: train
    normalize_observations: true
    n_steps: 256
    batch_size: 256
    n_epochs: 4
    gae_lambda: 0.94
    discount: 0.99
    entropy_coef: 0.0
    # The agent switches itself to greedy evaluation once it has solved the env (decided on
    # episodes only: a seeded run stops at the same episode every time), or at the budget.
    stats_window: 100
    train_until_solved: true
    solved_return: -100.0
    train_episodes: 3000
