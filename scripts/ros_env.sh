#!/usr/bin/env bash
# Runs a command inside the workspace environment: the venv as ROS underlay, the colcon install
# as overlay (exactly `source install/setup.bash` on a ROS machine). Usage: scripts/ros_env.sh CMD...
set -eo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${RL_VENV:-$ROOT/.venv}"
export AMENT_PREFIX_PATH="$VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export PATH="$VENV/bin:$PATH"
export VIRTUAL_ENV="$VENV"
# Safe by default: DDS discovery stays on this machine unless the user chose a range (with a
# subnet-wide range any host of the LAN can see, and inject into, a run; see the README).
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
# install/setup.bash reads unset variables; it is not written for `set -u`.
# shellcheck disable=SC1091
source "$ROOT/install/setup.bash"

exec "$@"
