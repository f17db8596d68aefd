"""topic pub's YAML values onto a message, as ros2 topic pub fills it."""
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from std_msgs.msg import Float64MultiArray, String

from rl_tools.message_values import fill_message, parse_values


def test_values_fill_fields_nested_messages_and_sequences_of_them():
    msg = fill_message(DiagnosticArray(), parse_values(
        "header: {frame_id: lab}\nstatus: [{name: env, level: 1, values: [{key: k, value: v}]}]"))
    assert msg.header.frame_id == 'lab'
    assert msg.status[0].name == 'env' and msg.status[0].values[0].key == 'k'


def test_integers_fill_floating_point_fields():
    msg = fill_message(Float64MultiArray(), parse_values('data: [1, 2.5]\nlayout: '
                                                         '{data_offset: 1}'))
    assert list(msg.data) == [1.0, 2.5] and msg.layout.data_offset == 1


def test_numbers_are_checked_against_their_type():
    msg = fill_message(DiagnosticArray(), parse_values('status: [{level: 2}]'))
    assert msg.status[0].level == b'\x02'
    with pytest.raises(ValueError, match=r'status\[0\]\.level: expected an integer in \[0, 255\]'):
        fill_message(DiagnosticArray(), parse_values('status: [{level: 300}]'))
    with pytest.raises(ValueError, match='layout.data_offset: expected an integer'):
        fill_message(Float64MultiArray(), parse_values('layout: {data_offset: 1.5}'))


def test_no_values_leave_the_defaults():
    assert fill_message(String(), parse_values('{}')) == String()
    assert fill_message(String(), parse_values('')) == String()


@pytest.mark.parametrize('text,named', [
    ('datum: x', "String has no field 'datum'"),
    ('data: 3', 'data: expected a string, got 3'),
    ('- 1', 'must be a YAML mapping')])
def test_bad_values_are_refused_naming_the_field(text, named):
    with pytest.raises(ValueError, match=named):
        fill_message(String(), parse_values(text))
