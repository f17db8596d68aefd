"""service VERB ...: ``ros2 service list/type/find/call`` without ros2cli, with their flags and
output shapes (docs/tools.md).

  list [-t] [-c] [--include-hidden-services]   the graph's services
  type SERVICE                                 the service's type
  find [-c] TYPE                               the services of a type
  call SERVICE TYPE [VALUES] [-r HZ]           a request given as YAML, and its response

As the topic tool, the verbs that list the graph wait for it to settle (--settle, --min-wait or
--spin-time, --max-wait).
"""
from __future__ import annotations

import sys
import time

import rclpy

from rl_tools.cli import POLL, TYPE_WAIT, GraphTool, parse_verb, run_tool
from rl_tools.graph import (StrictParser, add_discovery_options, add_hidden_option, is_hidden,
                            positive, print_names, print_service_list, service_list_parser)
from rl_tools.message_values import fill_message, parse_values


def build_verb_parsers() -> dict[str, StrictParser]:
    ls = service_list_parser()
    kind = StrictParser(prog='service type', description="Print a service's type.")
    kind.add_argument('service_name')
    add_hidden_option(kind, 'services')
    find = StrictParser(prog='service find', description='Output the services of a type.')
    find.add_argument('service_type', help='e.g. std_srvs/srv/Trigger')
    find.add_argument('-c', '--count-services', action='store_true',
                      help='only print the number of services')
    add_hidden_option(find, 'services')
    add_discovery_options(find)
    call = StrictParser(prog='service call', description='Call a service.')
    call.add_argument('service_name', help="e.g. '/lab1/reset'")
    call.add_argument('service_type', help="e.g. 'std_srvs/srv/Trigger'")
    values = call.add_mutually_exclusive_group()
    values.add_argument('values', nargs='?', default='{}',
                        help="the request's fields as YAML (e.g. '{a: 1, b: 2}'); default: "
                             "every field at its default")
    values.add_argument('--stdin', action='store_true', help='read the values from stdin')
    call.add_argument('-r', '--rate', metavar='N', type=positive(float),
                      help='repeat the call at this rate, in Hz')
    return {'list': ls, 'type': kind, 'find': find, 'call': call}


def import_service_type(name: str):
    """The service class of ``pkg/srv/Type`` (or ``pkg/Type``, as ros2cli takes it)."""
    parts = name.split('/')
    if len(parts) == 2:
        parts.insert(1, 'srv')
    try:
        package, kind, type_name = parts
        service = getattr(__import__(f'{package}.{kind}', fromlist=[type_name]), type_name)
    except (ImportError, AttributeError, ValueError):
        raise ValueError(f'the service type {name!r} is not installed') from None
    if not (hasattr(service, 'Request') and hasattr(service, 'Response')):
        raise ValueError(f'{name!r} is not a service type')
    return service


def list_services(node: GraphTool, args) -> int:
    node.settle(args.settle, args.min_wait, args.max_wait)
    return print_service_list(node.snapshot(), args)


def service_type(node: GraphTool, args) -> int:
    name = node.resolve_service_name(args.service_name)
    deadline = time.monotonic() + TYPE_WAIT
    while True:
        for found, types in node.get_service_names_and_types():
            if found == name and (args.include_hidden_services or not is_hidden(name)):
                print('\n'.join(types))
                return 0
        if time.monotonic() >= deadline:
            return 1   # as ros2cli: nothing printed
        rclpy.spin_once(node, timeout_sec=POLL)


def find_services(node: GraphTool, args) -> int:
    node.settle(args.settle, args.min_wait, args.max_wait)
    found = [name for name, types in
             node.snapshot().service_names_and_types(args.include_hidden_services)
             if args.service_type in types]
    return print_names(found, args.count_services)


def call_service(node: GraphTool, args) -> int:
    try:
        service = import_service_type(args.service_type)
        request = fill_message(service.Request(), parse_values(
            sys.stdin.read() if args.stdin else args.values))
    except ValueError as exc:
        print(f'service call: {exc}', file=sys.stderr)
        return 1
    client = node.create_client(service, node.resolve_service_name(args.service_name))
    if not client.service_is_ready():
        print('waiting for service to become available...', flush=True)
        while not client.wait_for_service(timeout_sec=1.0):
            pass   # as ros2cli: until it appears or the user stops the call
    period = None if args.rate is None else 1.0 / args.rate
    while True:
        print(f'requester: making request: {request!r}\n', flush=True)
        last_call = time.monotonic()
        future = client.call_async(request)
        rclpy.spin_until_future_complete(node, future)
        if future.exception() is not None:
            print(f'service call: the call failed: {future.exception()!r}', file=sys.stderr)
            return 1
        print(f'response:\n{future.result()!r}\n', flush=True)
        if period is None:
            return 0
        rest = last_call + period - time.monotonic()
        if rest > 0:
            time.sleep(rest)


VERBS = {'list': list_services, 'type': service_type, 'find': find_services,
         'call': call_service}


def parse_args(argv):
    return parse_verb('service', __doc__, build_verb_parsers(), argv)


def main(argv=None) -> int:
    args, ros_args = parse_args(sys.argv[1:] if argv is None else argv)
    name = f'_service_tool_{args.verb}'
    return run_tool('service', VERBS[args.verb], args, ros_args, name)


if __name__ == '__main__':
    raise SystemExit(main())
