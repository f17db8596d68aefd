# Parameters for `make demo` (ROS --params-file format). Node keys match in any namespace.
/**/env_node:
  ros__parameters:
    env_id: FrozenLake-v1
    map_name: 4x4
    is_slippery: true
    max_episode_steps: 100
    seed: 0
    num_envs: 1

/**/agent_node:
  ros__parameters:
    algorithm: q_learning
    # Not the env's seed: both would otherwise draw the very same random stream.
    seed: 1
    mode: train
    learning_rate: 0.1
    discount: 0.99
    initial_value: 0.0
    epsilon: 1.0
    epsilon_decay: 0.998
    epsilon_min: 0.01
    stats_window: 100
    q_table_every: 100
