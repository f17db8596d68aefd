"""param VERB ...: ``ros2 param list/get/set/dump`` without ros2cli, through the nodes' own
parameter services (rcl_interfaces ListParameters, GetParameters, SetParameters), with
ros2cli's flags and output shapes (docs/tools.md).

  list [NODE] [--param-type] [--filter REGEX] [--param-prefixes P...]  parameter names
  get NODE NAME [--hide-type]                                         one value
  set NODE NAME VALUE                                                 a change (VALUE as YAML)
  dump NODE                                                           every value (params file)
  describe NODE NAME...                                               types, descriptions, ranges
  load NODE FILE [--use-wildcard]                                     a params file's values

A parameter declared without a value (unset) is left out of the dump: a params file cannot
hold it.
"""
from __future__ import annotations

import sys
import time

import rclpy
import yaml
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import (get_parameter_value, parameter_dict_from_yaml_file,
                             parameter_value_to_python)
from rclpy.parameter_client import AsyncParameterClient

from rl_tools.cli import GraphTool, parse_verb, run_tool
from rl_tools.graph import (PARAMETER_TYPE_NAMES, StrictParser, absolute, param_list_parser,
                            print_param_list)

NODE_WAIT = 10.0    # seconds a verb waits for its node to appear (discovered by the call)
SERVICE_WAIT = 5.0  # seconds to wait for a node's parameter services, and for an answer
# dump: seconds to wait for every parameter's answer, and between two sends of one unanswered
DUMP_WAIT, RESEND_AFTER = 15.0, 2.0

# How ``ros2 param get`` labels a value, by its type.
LABELS = {
    ParameterType.PARAMETER_BOOL: 'Boolean value is:',
    ParameterType.PARAMETER_INTEGER: 'Integer value is:',
    ParameterType.PARAMETER_DOUBLE: 'Double value is:',
    ParameterType.PARAMETER_STRING: 'String value is:',
    ParameterType.PARAMETER_BYTE_ARRAY: 'Byte values are:',
    ParameterType.PARAMETER_BOOL_ARRAY: 'Boolean values are:',
    ParameterType.PARAMETER_INTEGER_ARRAY: 'Integer values are:',
    ParameterType.PARAMETER_DOUBLE_ARRAY: 'Double values are:',
    ParameterType.PARAMETER_STRING_ARRAY: 'String values are:',
}
def python_value(value):
    """A ParameterValue as plain Python (arrays as lists)."""
    value = parameter_value_to_python(value)
    return value.tolist() if hasattr(value, 'tolist') else (
        list(value) if isinstance(value, (tuple, list)) else value)


def format_get(value, hide_type: bool = False) -> str:
    """``ros2 param get``'s line for a ParameterValue."""
    if value.type == ParameterType.PARAMETER_NOT_SET:
        return 'None' if hide_type else 'Parameter not set.'
    plain = python_value(value)
    return str(plain) if hide_type else f'{LABELS[value.type]} {plain}'


def format_dump(full_name: str, names, values) -> str:
    """``ros2 param dump``'s YAML: the node's parameters under ``ros__parameters``, a name's
    dotted parts nested."""
    tree = {}
    for name, value in zip(names, values):
        *parents, leaf = name.split('.')
        branch = tree
        for part in parents:
            branch = branch.setdefault(part, {})
        branch[leaf] = python_value(value)
    return yaml.dump({full_name: {'ros__parameters': tree}}, default_flow_style=False)


def format_descriptor(descriptor) -> str:
    """``ros2 param describe``'s lines for a ParameterDescriptor."""
    lines = [f'Parameter name: {descriptor.name}',
             f'  Type: {PARAMETER_TYPE_NAMES.get(descriptor.type, "not set")}']
    if descriptor.description:
        lines.append(f'  Description: {descriptor.description}')
    lines.append('  Constraints:')
    if descriptor.read_only:
        lines.append('    Read only: true')
    ranges = list(descriptor.floating_point_range) + list(descriptor.integer_range)
    if ranges:
        lines += [f'    Min value: {ranges[0].from_value}', f'    Max value: {ranges[0].to_value}']
        if ranges[0].step:
            lines.append(f'    Step: {ranges[0].step}')
    if descriptor.additional_constraints:
        lines.append(f'    Additional constraints: {descriptor.additional_constraints}')
    return '\n'.join(lines)


def format_set_result(name: str, result) -> tuple[str, bool]:
    """``ros2 param load``'s line for one parameter, and whether it was set."""
    line = f'Set parameter {name} {"successful" if result.successful else "failed"}'
    return line + (f': {result.reason}' if result.reason else ''), result.successful


def build_verb_parsers() -> dict[str, StrictParser]:
    def node_verb(name, description):
        parser = StrictParser(prog=f'param {name}', description=description)
        parser.add_argument('node_name', help='full name of the node, e.g. /lab1/agent_node')
        parser.add_argument('--include-hidden-nodes', action='store_true',
                            help='consider hidden nodes as well')
        return parser

    ls = param_list_parser()
    get = node_verb('get', 'Get a parameter.')
    get.add_argument('parameter_name')
    get.add_argument('--hide-type', action='store_true', help='print the value alone')
    put = node_verb('set', 'Set a parameter.')
    put.add_argument('parameter_name')
    put.add_argument('value', help='the value, read as YAML (true, 3, 0.5, [1, 2], text)')
    dump = node_verb('dump', 'Print the parameters of a node as a params file (YAML).')
    describe = node_verb('describe', 'Show descriptive information about declared parameters.')
    describe.add_argument('parameter_names', nargs='+', help='names of the parameters')
    load = node_verb('load', 'Load a params file into a node.')
    load.add_argument('parameter_file', help='a params file (/ns/node: ros__parameters: ...)')
    load.add_argument('--use-wildcard', action='store_true',
                      help="also load the parameters of the '/**' entry")
    for parser in (get, put, dump, describe, load):
        parser.add_argument('--timeout', type=float, default=NODE_WAIT, metavar='N',
                            help=f'seconds to wait for the node to appear (default '
                                 f'{NODE_WAIT:g})')
    return {'list': ls, 'get': get, 'set': put, 'dump': dump, 'describe': describe,
            'load': load}


def call(node: GraphTool, future):
    rclpy.spin_until_future_complete(node, future, timeout_sec=SERVICE_WAIT)
    if not future.done():
        raise SystemExit('param: the node did not answer within '
                         f'{SERVICE_WAIT:g} s')
    return future.result()


def client_for(node: GraphTool, full_name: str, timeout: float) -> AsyncParameterClient:
    if not node.wait_for_node(full_name, timeout):
        raise SystemExit('Node not found')
    client = AsyncParameterClient(node, full_name)
    if not client.wait_for_services(timeout_sec=SERVICE_WAIT):
        raise SystemExit(f'Wait for service timed out waiting for parameter services for node '
                         f'{full_name}')
    return client


def list_parameters(node: GraphTool, args) -> int:
    def parameters(full_name, prefixes, with_types):
        client = AsyncParameterClient(node, full_name)
        if not client.wait_for_services(timeout_sec=SERVICE_WAIT):
            return None
        names = list(call(node, client.list_parameters(prefixes)).result.names)
        types = {d.name: d.type for d in call(node, client.describe_parameters(names))
                 .descriptors} if with_types and names else {}
        return names, types

    node.settle(args.settle, args.min_wait, args.max_wait)
    return print_param_list(node.snapshot(), args, parameters)


def get_parameter(node: GraphTool, args) -> int:
    client = client_for(node, absolute(args.node_name), args.timeout)
    values = call(node, client.get_parameters([args.parameter_name])).values
    if not values:
        print('Parameter not set', file=sys.stderr)
        return 1
    print(format_get(values[0], args.hide_type))
    return 0


def set_parameter(node: GraphTool, args) -> int:
    client = client_for(node, absolute(args.node_name), args.timeout)
    parameter = ParameterMsg(name=args.parameter_name, value=get_parameter_value(args.value))
    result = call(node, client.set_parameters([parameter])).results[0]
    if result.successful:
        print('Set parameter successful' + (f': {result.reason}' if result.reason else ''))
        return 0
    print('Setting parameter failed' + (f': {result.reason}' if result.reason else ''),
          file=sys.stderr)
    return 1


def dump_parameters(node: GraphTool, args) -> int:
    full_name = absolute(args.node_name)
    client = client_for(node, full_name, args.timeout)
    names = sorted(call(node, client.list_parameters()).result.names)
    # One request per name: a node answers a batch holding a parameter declared without a
    # value with no values at all. A request sent before the server has matched this client's
    # response reader goes unanswered (service discovery is asymmetric), so an unanswered one
    # is sent again every RESEND_AFTER seconds until DUMP_WAIT.
    answers: dict[str, object] = {}
    pending = {name: client.get_parameters([name]) for name in names}
    deadline = time.monotonic() + DUMP_WAIT
    resend_at = time.monotonic() + RESEND_AFTER
    while pending and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
        for name in [n for n, f in pending.items() if f.done()]:
            answers[name] = pending.pop(name).result()
        if pending and time.monotonic() >= resend_at:
            pending = {name: client.get_parameters([name]) for name in pending}
            resend_at = time.monotonic() + RESEND_AFTER
    kept, unanswered = [], sorted(pending)
    for name in names:
        answer = answers.get(name)
        if answer is not None and answer.values and \
                answer.values[0].type != ParameterType.PARAMETER_NOT_SET:
            kept.append((name, answer.values[0]))
    if unanswered:
        print(f'param dump: no value for {", ".join(unanswered)} (not set, or no answer)',
              file=sys.stderr)
    print(format_dump(full_name, [n for n, _ in kept], [v for _, v in kept]))
    return 0


def describe_parameters(node: GraphTool, args) -> int:
    client = client_for(node, absolute(args.node_name), args.timeout)
    descriptors = call(node, client.describe_parameters(args.parameter_names)).descriptors
    if not descriptors:   # a name the node does not have: it answers with none
        print('Parameter not set', file=sys.stderr)
        return 1
    for descriptor in descriptors:
        print(format_descriptor(descriptor))
    return 0


def load_parameters(node: GraphTool, args) -> int:
    full_name = absolute(args.node_name)
    try:
        with open(args.parameter_file) as stream:
            entries = yaml.safe_load(stream)
        # The node's entry (after the '/**' one with --use-wildcard); a file with only the
        # '/**' entry, with --use-wildcard; anything else is refused naming the file's nodes.
        wildcard_only = args.use_wildcard and isinstance(entries, dict) and \
            '/**' in entries and full_name not in entries
        parameters = list(parameter_dict_from_yaml_file(
            args.parameter_file, args.use_wildcard,
            target_nodes=['/**' if wildcard_only else full_name]).values())
    except (OSError, RuntimeError, yaml.YAMLError, AttributeError) as exc:
        print(f'param load: {exc}', file=sys.stderr)
        return 1
    client = client_for(node, full_name, args.timeout)
    results = call(node, client.set_parameters(parameters)).results
    failed = 0
    for parameter, result in zip(parameters, results):
        line, successful = format_set_result(parameter.name, result)
        print(line, file=sys.stdout if successful else sys.stderr)
        failed += not successful
    return int(failed > 0)


VERBS = {'list': list_parameters, 'get': get_parameter, 'set': set_parameter,
         'dump': dump_parameters, 'describe': describe_parameters, 'load': load_parameters}


def parse_args(argv):
    return parse_verb('param', __doc__, build_verb_parsers(), argv)


def main(argv=None) -> int:
    args, ros_args = parse_args(sys.argv[1:] if argv is None else argv)
    return run_tool('param', VERBS[args.verb], args, ros_args, '_param_tool')


if __name__ == '__main__':
    raise SystemExit(main())
