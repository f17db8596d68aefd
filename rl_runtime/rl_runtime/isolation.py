"""What keeps a run on this machine: the one place that decides the middleware environment of
every process our scripts and launchers start (``scripts/ros_env.sh`` runs its command through
``python -m rl_runtime.isolation CMD...``; ``rl_runtime.launching`` calls
:func:`isolated_environment`).

Unless the user chose ``SUBNET``, a profile file of their own or another RMW (which the profile
does not configure), Fast DDS gets the shipped loopback profile (``config/fastdds_loopback.xml``:
shared memory and UDP bound to 127.0.0.1 only, discovery by unicast to this host's loopback
ports) and the range ``SYSTEM_DEFAULT``, which leaves the profile as it is. ``LOCALHOST`` on
its own limits automatic discovery only: a host that names this one in ``ROS_STATIC_PEERS``
still reaches the run; and beside a profile it makes rmw_fastrtps add a UDP transport of its
own on every interface (rmw_fastrtps_shared_cpp ``create_participant``), so with the profile
the range is never left at ``LOCALHOST``. With ``SUBNET`` or a profile of their own the
range defaults to ``LOCALHOST``.
"""
from __future__ import annotations

import os
import sys

RANGE_VARIABLE = 'ROS_AUTOMATIC_DISCOVERY_RANGE'
# Fast DDS 2 reads the first; Fast DDS 3 the second. Either set means the user chose a profile.
PROFILE_VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
# The discovery range when the user has set none and the loopback profile does not apply.
DEFAULT_DISCOVERY_RANGE = 'LOCALHOST'
# The range that lets rmw_fastrtps take the loopback profile unchanged.
PROFILE_DISCOVERY_RANGE = 'SYSTEM_DEFAULT'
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
    profile = env.get(PROFILE_VARIABLES[0])
    return bool(profile) and profile == loopback_profile()


def isolated_environment(base=None) -> dict:
    """``base`` (default: ours) with the loopback profile (and ``SYSTEM_DEFAULT``) unless the
    user chose ``SUBNET``, a profile of their own or another RMW; then with the discovery
    range defaulted to ``LOCALHOST``."""
    env = dict(os.environ if base is None else base)
    if uses_loopback_profile(env):
        if env.get(RANGE_VARIABLE) != 'SUBNET':
            env[RANGE_VARIABLE] = PROFILE_DISCOVERY_RANGE
            return env
        del env[PROFILE_VARIABLES[0]]   # ours, inherited: the user now opens the run
    if env.get(RANGE_VARIABLE) == 'SUBNET' or any(env.get(v) for v in PROFILE_VARIABLES) \
            or env.get('RMW_IMPLEMENTATION', FAST_DDS_RMW) != FAST_DDS_RMW:
        env.setdefault(RANGE_VARIABLE, DEFAULT_DISCOVERY_RANGE)
        return env
    profile = loopback_profile()
    if profile is None:
        raise RuntimeError('rl_runtime is not installed (no share/rl_runtime/config/'
                           'fastdds_loopback.xml in AMENT_PREFIX_PATH): run `make setup`')
    env[PROFILE_VARIABLES[0]] = profile
    env[RANGE_VARIABLE] = PROFILE_DISCOVERY_RANGE
    return env


def runs_here(argv: list[str]) -> bool:
    """Whether CMD is ``python -m MODULE ...`` with this very interpreter: then it runs in this
    process (as ``-m`` runs it), which saves every call through scripts/ros_env.sh an
    interpreter start."""
    import shutil
    return len(argv) > 2 and argv[1] == '-m' and \
        shutil.which(argv[0]) == sys.executable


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
    from rl_runtime.stop_signals import follow_make
    follow_make()
    if runs_here(argv):
        import runpy
        os.environ.clear()
        os.environ.update(env)   # before the module loads the middleware, which reads it
        sys.argv = argv[2:]      # runpy puts the module's path first, as -m does
        runpy.run_module(argv[2], run_name='__main__', alter_sys=True)
        return 0
    try:
        os.execvpe(argv[0], argv, env)
    except OSError as exc:
        print(f'rl_runtime.isolation: cannot run {argv[0]}: {exc.strerror}', file=sys.stderr)
        return 127


if __name__ == '__main__':
    raise SystemExit(main(sys.argv[1:]))
