"""docs/rl_ros2.rviz shows the demo's map and markers with QoS that match their publishers."""
import os

import yaml

from rl_msgs_py import contract

RVIZ = os.path.join(os.path.dirname(__file__), '..', '..', 'docs', 'rl_ros2.rviz')


def test_rviz_config_shows_the_map_and_markers_of_the_demo():
    with open(RVIZ, encoding='utf-8') as f:
        config = yaml.safe_load(f)['Visualization Manager']
    assert config['Global Options']['Fixed Frame'] == contract.FRAME_MAP
    displays = {d['Topic']['Value']: d for d in config['Displays']}
    assert displays['/demo/' + contract.TOPIC_MAP]['Class'] == 'rviz_default_plugins/Map'
    latched = {contract.TOPIC_MAP, contract.TOPIC_POLICY_MARKERS, contract.TOPIC_BANDIT_MARKERS}
    for name in latched | {contract.TOPIC_ENV_MARKERS}:
        topic = displays['/demo/' + name]['Topic']
        # A latched topic is received by a late RViz only with a transient-local request.
        assert topic['Durability Policy'] == ('Transient Local' if name in latched
                                              else 'Volatile'), name
        assert topic['Reliability Policy'] == 'Reliable'
    for name in latched - {contract.TOPIC_MAP} | {contract.TOPIC_ENV_MARKERS}:
        assert displays['/demo/' + name]['Class'] == 'rviz_default_plugins/MarkerArray'
