"""Parameter values between ROS and the Foxglove protocol, parameter names, service schemas."""
import foxglove
import pytest
from rcl_interfaces.msg import ParameterType, ParameterValue

from rl_runtime.msgdefs import DefinitionSource
from rl_viz.ros_control import CallFailed, service_definitions, split_name, to_foxglove, to_ros


def test_names_split_at_the_first_dot():
    assert split_name('/demo/agent_node.mode') == ('/demo/agent_node', 'mode')
    assert split_name('/demo/agent_node.qos_overrides./state.depth') == (
        '/demo/agent_node', 'qos_overrides./state.depth')
    with pytest.raises(CallFailed, match='NODE.PARAMETER'):
        split_name('mode')


@pytest.mark.parametrize('value,declared,field,expected', [
    ('eval', ParameterType.PARAMETER_STRING, 'string_value', 'eval'),
    (1, ParameterType.PARAMETER_DOUBLE, 'double_value', 1.0),       # Foxglove sends 1 for 1.0
    (3.0, ParameterType.PARAMETER_INTEGER, 'integer_value', 3),
    (True, ParameterType.PARAMETER_BOOL, 'bool_value', True),
    ([1, 2.5], ParameterType.PARAMETER_DOUBLE_ARRAY, 'double_array_value', [1.0, 2.5]),
    (['a'], ParameterType.PARAMETER_STRING_ARRAY, 'string_array_value', ['a']),
])
def test_a_value_becomes_the_declared_type(value, declared, field, expected):
    out = to_ros(value, declared)
    got = getattr(out, field)
    assert out.type == declared and (list(got) if isinstance(expected, list) else got) == expected


@pytest.mark.parametrize('value,declared', [
    ('eval', ParameterType.PARAMETER_DOUBLE), (2.5, ParameterType.PARAMETER_INTEGER),
    (1, ParameterType.PARAMETER_BOOL), (True, ParameterType.PARAMETER_INTEGER),
    ([1, 'x'], ParameterType.PARAMETER_INTEGER_ARRAY)])
def test_a_value_of_another_type_is_refused(value, declared):
    with pytest.raises(CallFailed, match="not a value of the parameter's type"):
        to_ros(value, declared)


def test_ros_values_keep_their_type_on_the_wire():
    double = to_foxglove('/n.x', ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                double_value=2.0))
    assert double.type == foxglove.ParameterType.Float64 and double.get_value() == 2.0
    text = to_foxglove('/n.mode', ParameterValue(type=ParameterType.PARAMETER_STRING,
                                                 string_value='train'))
    assert text.type is None and text.get_value() == 'train'


def test_service_definitions_split_at_the_dashes():
    request, response = service_definitions('std_srvs/srv/Trigger', DefinitionSource())
    assert request.strip() == '' and 'bool success' in response and 'string message' in response
    request, response = service_definitions('rcl_interfaces/srv/SetParameters',
                                            DefinitionSource())
    assert 'MSG: rcl_interfaces/Parameter' in request and 'SetParametersResult' in response
