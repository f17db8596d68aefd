# Every target runs the idempotent setup first (venv + pinned wheels + colcon build).
SHELL := /bin/bash
ROS := scripts/ros_env.sh
ARGS ?=
# make demo DEMO=bandit runs the multi-armed bandit demo instead of FrozenLake Q-learning;
# DEMO=q_network|value_iteration|policy_iteration runs that FrozenLake agent; DEMO=a3c runs an
# A3C learner and asynchronous workers (rl_bringup.a3c_demo); DEMO=ppo (DEMO=dqn) trains PPO (DQN)
# on CartPole-v1 to its reward threshold (rl_bringup.deep_demo).
DEMO ?= frozenlake
DEEP_DEMOS := ppo dqn

.PHONY: setup demo test test-fast test-learning bench bandits info analyze play clean

setup:
	@scripts/setup.sh

## demo: train Q-learning on slippery FrozenLake across two node processes, then evaluate it
##       (DEMO=q_network|value_iteration|policy_iteration runs that agent instead;
##        DEMO=a3c: an A3C learner and 4 asynchronous workers, each with its own env node;
##        DEMO=ppo|dqn: PPO or DQN on CartPole-v1 until the last 100 episodes' mean return
##        is >= 475)
demo: setup
	@$(ROS) python -m $(if $(filter bandit,$(DEMO)),rl_bringup.bandit_demo,$(if $(filter a3c,$(DEMO)),rl_bringup.a3c_demo,$(if $(filter $(DEEP_DEMOS),$(DEMO)),rl_bringup.deep_demo --agent $(DEMO),rl_bringup.demo $(if $(DEMO),--agent $(DEMO))))) $(ARGS)

## bandits: the bandit testbed in-process (regret CSV + PNG with the Lai-Robbins and Auer bounds)
bandits: setup
	@$(ROS) python -m rl_experiments.bandit_experiments $(ARGS)

# Test workers: graph tests mostly wait on discovery and on their node processes, so one more
# worker than cores keeps both cores busy. Each test leases its own ROS domain.
TEST_WORKERS ?= 3
# --dist loadgroup: a test at a time to the next free worker, in collection order (the long
# tests first, tests/conftest.py), except the tests of a module sharing one run, which stay on
# one worker.
PARALLEL = $(if $(filter-out 0 1,$(TEST_WORKERS)),-n $(TEST_WORKERS) --dist loadgroup --no-loadscope-reorder)

## test: every test (pure, multi-process, ros2-run layout, several hosts), on parallel workers,
##       but the deep learners' reward-threshold runs (test-learning)
test: setup
	@$(ROS) python -m pytest -m "not learning" $(PARALLEL) $(ARGS)

## test-fast: the pure tier (the packages' own tests: no ROS graph)
test-fast: setup
	@$(ROS) python -m pytest -m "not graph and not learning" $(PARALLEL) $(ARGS)

## test-learning: the deep learners trained to Gymnasium's reward thresholds, in one process
##                and through the nodes
test-learning: setup
	@$(ROS) python -m pytest -m learning $(ARGS)

## bench: lock-step transitions/s through ROS vs raw rclpy ping-pong vs in-process Gymnasium,
##        then the list and lifecycle verbs' seconds with the graph daemon warm, cold and beside
##        two busy loops (bench/graph_verbs.py)
##        and the Gymnasium client (RosVectorEnv) vs CartPole in process (bench/gym_client.py)
bench: setup
	@$(ROS) python bench/lockstep.py $(ARGS)
	@$(ROS) python bench/graph_verbs.py
	@$(ROS) python bench/gym_client.py $(filter --quick,$(ARGS))

# The bag for info / analyze / play: BAG=bags/NAME (default: the newest bag under bags/).
BAG ?= $(shell ls -td bags/*/ 2>/dev/null | head -1)

## info: topics, types, counts, duration of a bag, like ros2 bag info (any bag, even a crashed one)
info: setup
	@scripts/ros2 bag info $(BAG) $(ARGS)

## analyze: learning curve + Q-table PNGs, per-episode CSV and summary into results/<bag name>/
analyze: setup
	@scripts/ros2 bag analyze $(BAG) $(ARGS)

## play: replay a bag with its original timing and QoS (ARGS='-r 2.0 --loop ...')
play: setup
	@scripts/ros2 bag play $(BAG) $(ARGS)

clean:
	rm -rf build install log
