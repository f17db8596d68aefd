"""The children of our launchers discover only this machine unless the user chose otherwise."""
from rl_runtime.launching import launch_environment


def test_discovery_stays_on_this_machine_by_default():
    assert launch_environment({})['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'


def test_a_discovery_range_the_user_set_is_kept():
    env = launch_environment({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET', 'ROS_DOMAIN_ID': '42'})
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET' and env['ROS_DOMAIN_ID'] == '42'
