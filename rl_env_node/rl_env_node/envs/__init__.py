"""Pure environments and their configs; nothing here imports ROS."""
