# Every target runs the idempotent setup first (venv + pinned wheels + colcon build).
SHELL := /bin/bash
ROS := scripts/ros_env.sh
ARGS ?=
# make demo DEMO=bandit runs the multi-armed bandit demo instead of FrozenLake Q-learning;
# DEMO=q_network|value_iteration|policy_iteration runs that FrozenLake agent.
DEMO ?= frozenlake

.PHONY: setup demo test bench bandits clean

setup:
	@scripts/setup.sh

## demo: train Q-learning on slippery FrozenLake across two node processes, then evaluate it
##       (DEMO=q_network|value_iteration|policy_iteration runs that agent instead)
demo: setup
	@$(ROS) python -m $(if $(filter bandit,$(DEMO)),rl_bringup.bandit_demo,rl_bringup.demo $(if $(DEMO),--agent $(DEMO))) $(ARGS)

## bandits: the bandit testbed in-process (regret CSV + PNG with the Lai-Robbins and Auer bounds)
bandits: setup
	@$(ROS) python -m rl_bringup.bandit_experiments $(ARGS)

## test: every test (pure, multi-process, ros2-run layout, two hosts)
test: setup
	@$(ROS) python -m pytest $(ARGS)

## bench: lock-step transitions/s through ROS vs raw rclpy ping-pong vs in-process Gymnasium
bench: setup
	@$(ROS) python bench/lockstep.py $(ARGS)

clean:
	rm -rf build install log
