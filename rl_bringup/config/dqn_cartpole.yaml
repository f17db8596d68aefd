# `make demo DEMO=dqn`: DQN (rl_agent_node/dqn.py) on CartPole-v1 across node processes, until
# the mean return of the last 100 training episodes reaches Gymnasium's threshold of 475. The
# learner's parameters are rl_experiments.deep_rl_study's preset for this env (the RL
# Baselines3 Zoo's CartPole DQN cadence, with Double DQN, a smaller network, the step size
# annealed to 0 and exploration ending at 0). With one env and both seeds 0 it is the study's
# seed 0 (`deep_rl_study --algorithm dqn --seeds 0`), step for step.
/**/env_node:
  ros__parameters:
    env_id: CartPole-v1
    seed: 0
    num_envs: 1

/**/agent_node:
  ros__parameters:
    algorithm: dqn
    # The agent's generator is derived from its seed with the agent's tag, so the same seed
    # as the env's draws a different stream.
    seed: 0
    mode: train
    learning_rate: 0.0023
    anneal_steps: 100000
    batch_size: 64
    buffer_size: 100000
    learning_starts: 1000
    discount: 0.99
    target_update_every: 128
    target_tau: 1.0
    train_every: 256
    gradient_steps: 128
    exploration_steps: 8000
    epsilon_min: 0.0
    double_dqn: true
    hidden_units: 64
    # The agent switches itself to greedy evaluation once it has solved the env (decided on
    # episodes only: a seeded run stops at the same episode every time), or at the budget.
    stats_window: 100
    train_until_solved: true
    solved_return: 475.0
    train_episodes: 2000
