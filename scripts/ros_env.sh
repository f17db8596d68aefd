#!/usr/bin/env bash
# Runs a command inside the workspace environment: the venv as ROS underlay, the colcon install
# as overlay (exactly `source install/setup.bash` on a ROS machine). Usage: scripts/ros_env.sh CMD...
set -eo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${RL_VENV:-$ROOT/.venv}"
export AMENT_PREFIX_PATH="$VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export PATH="$VENV/bin:$PATH"
export VIRTUAL_ENV="$VENV"
# install/setup.bash reads unset variables; it is not written for `set -u`.
# shellcheck disable=SC1091
source "$ROOT/install/setup.bash"

exec "$@"
