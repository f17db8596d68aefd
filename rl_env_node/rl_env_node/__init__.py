"""A ROS 2 node serving Gymnasium environments (FrozenLake, multi-armed bandits) over the rl_msgs_py contract."""
