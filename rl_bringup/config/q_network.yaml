# `make demo DEMO=q_network`: the survey's Q-network (one-hot state -> linear layer -> Q-values)
# trained by SGD on the squared TD error; hidden_units, replay and a target network optional.
/**/env_node:
  ros__parameters:
    env_id: FrozenLake-v1
    map_name: 4x4
    is_slippery: true
    max_episode_steps: 100
    seed: 0
    num_envs: 16

/**/agent_node:
  ros__parameters:
    algorithm: q_network
    seed: 0
    mode: train
    learning_rate: 0.05
    discount: 0.99
    hidden_units: 0
    use_bias: false
    init_scale: 0.01
    epsilon: 1.0
    epsilon_decay: 0.998
    epsilon_min: 0.01
    replay_capacity: 0
    batch_size: 32
    target_update_every: 0
    stats_window: 100
    q_table_every: 100
    # The agent's stopping rule (docs/learning.md): the greedy policy evaluated exactly every
    # 100 training episodes; training ends once it stays within 1% of the best stationary value.
    stop_rule: converged
    evaluate_every: 100
    stop_tolerance: 0.01
    stop_patience: 5
    min_train_episodes: 1000
    train_episodes: 20000
