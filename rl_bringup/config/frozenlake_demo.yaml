# Parameters for `make demo` (ROS --params-file format). Node keys match in any namespace.
# The learner and the stopping rule are the ones docs/learning.md measured to settle at the
# optimum on both standard maps and two random ones.
/**/env_node:
  ros__parameters:
    env_id: FrozenLake-v1
    map_name: 4x4
    is_slippery: true
    max_episode_steps: 100
    seed: 0
    num_envs: 64

/**/agent_node:
  ros__parameters:
    algorithm: q_learning
    # Not the env's seed: both would otherwise draw the very same random stream.
    seed: 1
    mode: train
    # Step size 1 / n(s, a)^0.51, never below 0.02 (Even-Dar & Mansour's polynomial rate);
    # gamma 0.995 makes the discounted optimum the best policy within 200 steps on 8x8;
    # optimistic values explore a map whose goal random play never finds.
    learning_rate_schedule: visits
    learning_rate_exponent: 0.51
    learning_rate_min: 0.02
    discount: 0.995
    initial_value: 1.0
    epsilon: 1.0
    epsilon_decay: 0.9997
    epsilon_min: 0.01
    stats_window: 100
    q_table_every: 100
    # Training ends by itself, decided by episodes only (the same run on every machine):
    # once 5 exact evaluations in a row (one every 100 training episodes) are within 1% of the
    # best stationary policy's value, after 100 evaluations without progress, or after
    # train_episodes; the agent then acts with the best policy it evaluated.
    stop_rule: converged
    evaluate_every: 100
    stop_tolerance: 0.01
    stop_patience: 5
    plateau_patience: 100
    min_train_episodes: 1000
    train_episodes: 20000
