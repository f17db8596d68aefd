"""What keeps a run on this machine: the one place that decides the middleware environment of
every process our scripts and launchers start (``scripts/ros_env.sh`` runs its command through
``python -m rl_runtime.isolation CMD...``; ``rl_runtime.launching`` calls
:func:`isolated_environment`).

Unless the user chose otherwise, discovery is limited to this machine
(``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) *and* Fast DDS gets the shipped loopback profile
(``config/fastdds_loopback.xml``: shared memory and UDP bound to 127.0.0.1 only). LOCALHOST on
its own limits automatic discovery only: a host that names this one in ``ROS_STATIC_PEERS``
still reaches the run. The user opts out by choosing ``SUBNET`` or a profile file of their own
(or another RMW, which the profile does not configure).
"""
from __future__ import annotations

import os
import sys

RANGE_VARIABLE = 'ROS_AUTOMATIC_DISCOVERY_RANGE'
# Fast DDS 2 reads the first; Fast DDS 3 the second. Either set means the user chose a profile.
PROFILE_VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
# The discovery range when the user has set none: this machine only.
DEFAULT_DISCOVERY_RANGE = 'LOCALHOST'
FAST_DDS_RMW = 'rmw_fastrtps_cpp'


def loopback_profile() -> str | None:
    """The installed loopback profile, None when rl_runtime is not in the ament index."""
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    try:
        share = get_package_share_directory('rl_runtime', print_warning=False)
    except (PackageNotFoundError, ValueError):
        return None
    path = os.path.join(share, 'config', 'fastdds_loopback.xml')
    return path if os.path.isfile(path) else None


def uses_loopback_profile(env) -> bool:
    """Whether ``env`` gives Fast DDS the shipped loopback profile."""
    return bool(env.get(PROFILE_VARIABLES[0])) and env[PROFILE_VARIABLES[0]] == loopback_profile()


def isolated_environment(base=None) -> dict:
    """``base`` (default: ours) with the discovery range defaulted to this machine and, unless
    the user chose ``SUBNET``, a profile of their own or another RMW, the loopback profile."""
    env = dict(os.environ if base is None else base)
    env.setdefault(RANGE_VARIABLE, DEFAULT_DISCOVERY_RANGE)
    if env[RANGE_VARIABLE] == 'SUBNET' or any(env.get(v) for v in PROFILE_VARIABLES) \
            or env.get('RMW_IMPLEMENTATION', FAST_DDS_RMW) != FAST_DDS_RMW:
        return env
    profile = loopback_profile()
    if profile is None:
        raise RuntimeError('rl_runtime is not installed (no share/rl_runtime/config/'
                           'fastdds_loopback.xml in AMENT_PREFIX_PATH): run `make setup`')
    env[PROFILE_VARIABLES[0]] = profile
    return env


def main(argv: list[str]) -> int:
    """``python -m rl_runtime.isolation CMD [ARGS...]``: runs CMD in the isolated environment."""
    if not argv:
        print('usage: python -m rl_runtime.isolation CMD [ARGS...]', file=sys.stderr)
        return 2
    try:
        env = isolated_environment()
    except RuntimeError as exc:
        print(f'rl_runtime.isolation: {exc}', file=sys.stderr)
        return 1
    try:
        os.execvpe(argv[0], argv, env)
    except OSError as exc:
        print(f'rl_runtime.isolation: cannot run {argv[0]}: {exc.strerror}', file=sys.stderr)
        return 127


if __name__ == '__main__':
    raise SystemExit(main(sys.argv[1:]))
