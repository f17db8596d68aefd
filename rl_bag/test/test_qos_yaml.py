"""QoS profiles and bag metadata serialised as rosbag2 (yaml-cpp, metadata version 9)."""
import yaml

from rl_bag.metadata import BagMetadata, FileInfo, TopicInfo
from rl_runtime.qos_profiles import (INFINITE, Qos, adapt_offer_to_recorded_offers,
                                     adapt_request_to_offers, parse_profiles, serialize_profiles)

ENDPOINT = Qos(history='unknown', depth=0, reliability='reliable', durability='volatile',
               liveliness='automatic')

# What `ros2 bag record` (Jazzy) stores in the channel metadata for one Fast DDS publisher.
EXPECTED = '''- history: unknown
  depth: 0
  reliability: reliable
  durability: volatile
  deadline:
    sec: 9223372036
    nsec: 854775807
  lifespan:
    sec: 9223372036
    nsec: 854775807
  liveliness: automatic
  liveliness_lease_duration:
    sec: 9223372036
    nsec: 854775807
  avoid_ros_namespace_conventions: false'''


def test_offered_qos_profiles_text_is_yaml_cpp_layout():
    assert serialize_profiles([ENDPOINT]) == EXPECTED
    assert serialize_profiles([]) == '[]'


def test_profiles_round_trip_and_old_integer_form():
    assert parse_profiles(serialize_profiles([ENDPOINT, Qos()])) == [ENDPOINT, Qos()]
    old = EXPECTED.replace('history: unknown', 'history: 3').replace(
        'reliability: reliable', 'reliability: 1').replace(
        'durability: volatile', 'durability: 2').replace('liveliness: automatic',
                                                         'liveliness: 1')
    assert parse_profiles(old) == [ENDPOINT]
    foxy = EXPECTED.replace('sec: 9223372036\n    nsec: 854775807',
                            'sec: 2147483647\n    nsec: 4294967295')
    assert parse_profiles(foxy)[0].deadline == INFINITE


def test_subscription_and_playback_profiles_follow_rosbag2_rules():
    latched = Qos(durability='transient_local')
    best_effort = Qos(reliability='best_effort')
    assert adapt_request_to_offers([latched, latched]).latched
    assert not adapt_request_to_offers([latched, Qos()]).latched
    assert adapt_request_to_offers([Qos(), best_effort]).reliability == 'best_effort'
    assert adapt_offer_to_recorded_offers([latched], depth=1) == \
        Qos(history='keep_last', depth=1, durability='transient_local')
    assert adapt_offer_to_recorded_offers([latched, Qos()], depth=7) == Qos(depth=7)


def test_metadata_yaml_layout_and_round_trip():
    meta = BagMetadata(relative_file_paths=['run_0.mcap'],
                       files=[FileInfo('run_0.mcap', 100, 50, 2)],
                       topics=[TopicInfo('/chatter', 'std_msgs/msg/String', 'cdr', [ENDPOINT],
                                         'RIHS01_ab', 2)],
                       starting_time=100, duration=50, message_count=2, ros_distro='jazzy')
    text = meta.yaml_file_text()
    assert text.startswith('rosbag2_bagfile_information:\n  version: 9\n'
                           '  storage_identifier: mcap\n  duration:\n    nanoseconds: 50\n')
    assert '  topics_with_message_count:\n    - topic_metadata:\n        name: /chatter\n' in text
    assert '        offered_qos_profiles:\n          - history: unknown\n' in text
    assert '  compression_format: ""\n' in text and '  custom_data: ~\n' in text
    assert text.endswith('  ros_distro: jazzy')
    assert BagMetadata.from_node(yaml.safe_load(text)['rosbag2_bagfile_information']) == meta
    # The MCAP record holds the same structure without the top-level key.
    assert yaml.safe_load(meta.serialized()) == \
        yaml.safe_load(text)['rosbag2_bagfile_information']
