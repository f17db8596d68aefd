#!/usr/bin/env bash
# One idempotent setup step: a CPython 3.12 venv (.venv) with the pinned ROS 2 Jazzy wheels and
# the project's dependencies, then `colcon build` of the workspace with the venv as underlay.
# Re-running it when nothing changed only compares two hashes and returns.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${RL_VENV:-$ROOT/.venv}"
cd "$ROOT"

find_python312() {
    local candidate
    if [ -n "${PYTHON312:-}" ]; then echo "$PYTHON312"; return 0; fi
    for candidate in python3.12 /usr/bin/python3.12 /usr/local/bin/python3.12; do
        if command -v "$candidate" >/dev/null 2>&1 \
            && "$candidate" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 12))' 2>/dev/null; then
            command -v "$candidate"; return 0
        fi
    done
    # pyenv keeps interpreters under $(pyenv root)/versions/3.12.*; the shim may not select one.
    local roots=()
    if command -v pyenv >/dev/null 2>&1; then roots+=("$(pyenv root)"); fi
    roots+=("${PYENV_ROOT:-$HOME/.pyenv}")
    for root in "${roots[@]}"; do
        for candidate in $(ls -d "$root"/versions/3.12*/bin/python3.12 2>/dev/null | sort -V -r); do
            if "$candidate" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 12))' 2>/dev/null; then
                echo "$candidate"; return 0
            fi
        done
    done
    return 1
}

if [ ! -x "$VENV/bin/python" ]; then
    if ! PY312="$(find_python312)"; then
        cat >&2 <<'MSG'
setup: no CPython 3.12 found.
ROS 2 Jazzy's PyPI wheels exist for CPython 3.12 only. Install one, then re-run:
  - Debian/Ubuntu:  apt-get install python3.12 python3.12-venv
  - pyenv:          pyenv install 3.12
  - or point to it: PYTHON312=/path/to/python3.12 make demo
MSG
        exit 1
    fi
    echo "setup: creating $VENV with $PY312"
    "$PY312" -m venv "$VENV"
fi

req_hash="$(cat requirements.txt constraints.txt | sha256sum | cut -d' ' -f1)"
if [ "$(cat "$VENV/.requirements.sha256" 2>/dev/null)" != "$req_hash" ]; then
    echo "setup: installing pinned dependencies into $VENV"
    "$VENV/bin/python" -m pip install --quiet --disable-pip-version-check \
        -r requirements.txt -c constraints.txt 2>&1 | { grep -v 'is ignored: it is neither a file nor a directory' || true; }
    echo "$req_hash" > "$VENV/.requirements.sha256"
fi

# The venv is a ROS prefix (share/ament_index, lib/, .msg files); make it the underlay.
export AMENT_PREFIX_PATH="$VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export PATH="$VENV/bin:$PATH"

# Rebuild only when a package file changed since the last successful build. A file removed or
# renamed in a package would linger in build/ and install/ (stale imports keep working here
# only), so when the list of files changes the build starts from scratch.
pkg_files() { find rl_*/ -type f -not -path '*/__pycache__/*' -not -name '*.pyc' -print0 | sort -z; }
src_hash="$(pkg_files | xargs -0 sha256sum | sha256sum | cut -d' ' -f1)"
names_hash="$(pkg_files | sha256sum | cut -d' ' -f1)"
if [ "$(cat install/.names.sha256 2>/dev/null)" != "$names_hash" ]; then
    rm -rf build install
fi
if [ "$(cat install/.sources.sha256 2>/dev/null)" != "$src_hash" ]; then
    echo "setup: colcon build"
    mkdir -p log
    colcon build --base-paths "$ROOT" --event-handlers console_direct- summary- \
        > log/colcon-build.txt 2>&1 || { mkdir -p log; cat log/colcon-build.txt >&2 || true; exit 1; }
    echo "$src_hash" > install/.sources.sha256
    echo "$names_hash" > install/.names.sha256
fi
