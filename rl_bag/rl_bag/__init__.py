"""Records RL runs to rosbag2-compatible MCAP, replays them, and analyses them from the file
alone."""
