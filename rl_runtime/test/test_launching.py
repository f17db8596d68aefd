"""The children of our launchers discover only this machine unless the user chose otherwise."""
from rl_runtime.launching import launch_environment


def test_discovery_stays_on_this_machine_by_default():
    assert launch_environment({})['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'


def test_a_discovery_range_the_user_set_is_kept():
    env = launch_environment({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', 'ROS_DOMAIN_ID': '42'})
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET' and env['ROS_DOMAIN_ID'] == '42'


def test_a_member_ending_with_a_code_it_may_end_with_fails_nothing_and_is_reported_once(
        tmp_path):
    """What the demo does with a recorder whose bag was cut short (exit 74): the run goes on,
    and the end is reported once; any other member's error (or its own other codes) still
    ends the launch."""
    import sys

    import pytest

    from rl_runtime.launching import Launch, NodeExited

    def member(code: int) -> list[str]:
        return [sys.executable, '-c', f'import sys; print("recorder: disk full"); '
                                      f'sys.exit({code})']

    ended = []
    with Launch(str(tmp_path)) as launch:
        recorder = launch.start('recorder', member(74), may_end=(74,), on_end=ended.append)
        recorder.wait()
        assert launch.failed() == []
        launch.check_alive()
        launch.check_alive()
        assert ended == [recorder] and 'recorder: disk full' in recorder.log()
        other = launch.start('other', member(74))      # no may_end: a failure
        other.wait()
        with pytest.raises(NodeExited, match='other exited with 74'):
            launch.check_alive()
        assert ended == [recorder]
    with Launch(str(tmp_path / 'again')) as launch:
        crashed = launch.start('recorder', member(1), may_end=(74,), on_end=ended.append)
        crashed.wait()
        assert launch.failed() == [crashed]
        with pytest.raises(NodeExited, match='recorder exited with 1'):
            launch.check_alive()

