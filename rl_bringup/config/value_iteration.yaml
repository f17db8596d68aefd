# `make demo DEMO=value_iteration`: plan from the env's model on the wire, then act greedily.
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
    algorithm: value_iteration
    seed: 0
    discount: 0.999
    tolerance: 1.0e-10
    max_iterations: 100000
    reward_convention: env      # survey: holes -1, goal +1, as the survey's Figure 9
    stats_window: 100
    q_table_every: 100
