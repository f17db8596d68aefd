"""Run orchestration for the RL nodes: parameter files, the demo, a ros2-run-style runner and topic inspection."""
