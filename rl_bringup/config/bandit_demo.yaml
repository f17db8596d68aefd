# Parameters of the bandit demo (python -m rl_bringup.bandit_demo; ROS --params-file format).
# The strategy and its own parameters come from the demo's --strategy (default ucb1; presets in
# rl_bringup/bandit_runs.py), so this file holds only what every strategy shares.
/**/env_node:
  ros__parameters:
    env_id: Bandit-v0
    seed: 1
    arms: 10
    # The instance of docs/bandits.md: best arm 3 (0.8), closest rival arm 7 (0.7).
    probs: [0.30, 0.55, 0.20, 0.80, 0.45, 0.60, 0.10, 0.70, 0.35, 0.50]
    distribution: bernoulli
    horizon: 10000
    drift: 0.0

/**/agent_node:
  ros__parameters:
    seed: 2
    # One episode of `horizon` pulls learns; after it the agent only exploits.
    train_episodes: 1
    q_table_every: 1
    # Snapshots of the estimates and counts while the (long) episode runs.
    snapshot_period: 0.5
