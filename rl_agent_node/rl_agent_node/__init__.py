"""A ROS 2 node running tabular RL agents (Q-learning, bandit strategies) over the rl_msgs_py contract."""
