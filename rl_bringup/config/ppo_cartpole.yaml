# `make demo DEMO=ppo`: PPO (rl_agent_node/ppo.py) on CartPole-v1 across node processes, until
# the mean return of the last 100 training episodes reaches Gymnasium's threshold of 475. The
# learner's parameters are rl_experiments.deep_rl_study's preset for this env (the RL
# Baselines3 Zoo's tuned CartPole PPO, with smaller networks).
/**/env_node:
  ros__parameters:
    env_id: CartPole-v1
    seed: 0
    num_envs: 8

/**/agent_node:
  ros__parameters:
    algorithm: ppo
    # Not the env's seed: both would otherwise draw the very same random stream.
    seed: 1
    mode: train
    n_steps: 32
    batch_size: 256
    n_epochs: 20
    gae_lambda: 0.8
    discount: 0.98
    learning_rate: 0.001
    anneal_steps: 100000
    clip_range: 0.2
    # The agent switches itself to greedy evaluation once it has solved the env (decided on
    # episodes only: a seeded run stops at the same episode every time), or at the budget.
    stats_window: 100
    train_until_solved: true
    solved_return: 475.0
    train_episodes: 5000
