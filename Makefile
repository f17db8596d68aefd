# Every target runs the idempotent setup first (venv + pinned wheels + colcon build).
SHELL := /bin/bash
ROS := scripts/ros_env.sh
ARGS ?=

.PHONY: setup demo test bench clean

setup:
	@scripts/setup.sh

## demo: train Q-learning on slippery FrozenLake across two node processes, then evaluate it
demo: setup
	@$(ROS) python -m rl_bringup.demo $(ARGS)

## test: every test (pure, multi-process, ros2-run layout, two hosts)
test: setup
	@$(ROS) python -m pytest $(ARGS)

## bench: lock-step transitions/s through ROS vs raw rclpy ping-pong vs in-process Gymnasium
bench: setup
	@$(ROS) python bench/lockstep.py $(ARGS)

clean:
	rm -rf build install log
