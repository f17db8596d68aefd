#!/usr/bin/env bash
# Runs a command inside the workspace environment: the venv as ROS underlay, the colcon install
# as overlay (exactly `source install/setup.bash` on a ROS machine). Usage: scripts/ros_env.sh CMD...
set -eo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${RL_VENV:-$ROOT/.venv}"
export AMENT_PREFIX_PATH="$VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export PATH="$VENV/bin:$PATH"
export VIRTUAL_ENV="$VENV"
# What the ROS wheels' bootstrapper (ros_wheels_bootstrapper.pth) does at every interpreter start
# that lacks it, by running the interpreter a second time: their libraries on the loader's path.
# Done here once, every Python process below starts once.
if [ -z "${_ROS_WHEELS_BOOTSTRAP_COMPLETE:-}" ]; then
    for libs in "$VENV"/lib/python3*/site-packages/ros_*.libs; do
        [ -d "$libs" ] && LD_LIBRARY_PATH="$libs${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
    done
    export LD_LIBRARY_PATH="$VENV/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
    export _ROS_WHEELS_BOOTSTRAP_COMPLETE=1
fi
# install/setup.bash reads unset variables; it is not written for `set -u`.
# shellcheck disable=SC1091
source "$ROOT/install/setup.bash"

# Safe by default: unless the user chose SUBNET or a Fast DDS profile of their own, DDS stays on
# this machine (the loopback-only profile; docs/security.md). The rule lives in
# rl_runtime.isolation, which our launchers apply too (one interpreter start); it runs CMD.
exec python -m rl_runtime.isolation "$@"
