"""Schema text: rosbag2's full-definition layout, checked against texts assembled by hand."""
from pathlib import Path

import pytest

from rl_runtime.msgdefs import (DefinitionSource, SEPARATOR, msg_dependencies, share_directory,
                                split_type_name)

SOURCE = DefinitionSource()


def msg_file(type_name: str) -> str:
    package, name = split_type_name(type_name)
    return (share_directory(package) / 'msg' / f'{name}.msg').read_bytes().decode()


def by_hand(root: str, *deps: str) -> str:
    """Root text, then each dependency after 80 '=' and 'MSG: pkg/Type', in the order given."""
    text = msg_file(root)
    for dep in deps:
        text += '\n' + '=' * 80 + '\n' + f'MSG: {dep}\n' + msg_file(dep)
    return text


@pytest.mark.parametrize('type_name,deps', [
    ('std_msgs/msg/String', ()),
    ('std_msgs/msg/Float64MultiArray', ('std_msgs/MultiArrayLayout',
                                        'std_msgs/MultiArrayDimension')),
    ('std_msgs/msg/Int64MultiArray', ('std_msgs/MultiArrayLayout',
                                      'std_msgs/MultiArrayDimension')),
    # Sorted names at each level, depth first: DiagnosticStatus < std_msgs/Header.
    ('diagnostic_msgs/msg/DiagnosticArray', ('diagnostic_msgs/DiagnosticStatus',
                                             'diagnostic_msgs/KeyValue', 'std_msgs/Header',
                                             'builtin_interfaces/Time')),
])
def test_full_text_matches_rosbag2_layout(type_name, deps):
    definition = SOURCE.get(type_name)
    assert definition.encoding == 'ros2msg'
    assert definition.text == by_hand(type_name, *deps)


def test_each_dependency_appears_once():
    # rcl_interfaces/Log: builtin_interfaces/Time is reached once only.
    text = SOURCE.get('rcl_interfaces/msg/ParameterEvent').text
    headers = [line for line in text.splitlines() if line.startswith('MSG: ')]
    assert len(headers) == len(set(headers))
    assert 'MSG: builtin_interfaces/Time' in headers
    assert SEPARATOR.strip() == '=' * 80


def test_dependency_parsing_skips_comments_constants_and_primitives():
    text = ('# Header header (comment, not a field)\nuint8 OK=0\nstring<=5 name\n'
            'float64[] data\nPoint[3] corners\n  geometry_msgs/Vector3 v # x\n'
            'string[<=4] tags\nbuiltin_interfaces/Time stamp\n')
    assert msg_dependencies(text, 'geometry_msgs') == [
        'builtin_interfaces/Time', 'geometry_msgs/Point', 'geometry_msgs/Vector3']


def test_unknown_type_gives_empty_unknown_definition():
    definition = SOURCE.get('no_such_pkg/msg/Thing')
    assert (definition.encoding, definition.text) == ('unknown', '')
    assert SOURCE.get('not a type').encoding == 'unknown'


def test_type_hash_comes_from_the_installed_type_description():
    assert SOURCE.type_hash('std_msgs/msg/String') == \
        'RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18'
    assert SOURCE.type_hash('no_such_pkg/msg/Thing') == ''


def test_share_directory_uses_the_ament_index(tmp_path, monkeypatch):
    prefix = tmp_path / 'prefix'
    (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages').mkdir(parents=True)
    (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'demo_msgs').touch()
    (prefix / 'share' / 'demo_msgs' / 'msg').mkdir(parents=True)
    Path(prefix / 'share' / 'demo_msgs' / 'msg' / 'Pair.msg').write_text('Item a\nItem b\n')
    Path(prefix / 'share' / 'demo_msgs' / 'msg' / 'Item.msg').write_text('int32 x\n')
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(prefix))
    source = DefinitionSource()
    assert source.get('demo_msgs/msg/Pair').text == \
        'Item a\nItem b\n\n' + SEPARATOR + 'MSG: demo_msgs/Item\nint32 x\n'
