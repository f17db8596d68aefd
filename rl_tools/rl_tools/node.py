"""node VERB ...: ``ros2 node list`` and ``ros2 node info`` without ros2cli, with their flags
and output shapes (docs/tools.md).

  list [-a] [-c]               the graph's nodes, by full name
  info NODE [--include-hidden] the node's subscriptions, publications, services and actions

As the topic tool: ``list`` asks the graph daemon first; otherwise a verb waits for the graph
to settle (--settle, --min-wait or --spin-time, --max-wait).
"""
from __future__ import annotations

import sys

from rclpy.action.graph import (get_action_client_names_and_types_by_node,
                                get_action_server_names_and_types_by_node)

from rl_tools.cli import GraphTool, parse_verb, run_tool
from rl_tools.graph import (StrictParser, add_discovery_options, is_hidden, node_list_parser,
                            print_node_list)

SECTIONS = ('Subscribers', 'Publishers', 'Service Servers', 'Service Clients',
            'Action Servers', 'Action Clients')


def split_node_name(full_name: str) -> tuple[str, str]:
    """(name, namespace) of ``/ns/name`` (a name without a leading / is absolute too)."""
    full_name = full_name if full_name.startswith('/') else '/' + full_name
    namespace, name = full_name.rsplit('/', 1)
    return name, namespace or '/'


def format_node_info(full_name: str, sections: dict) -> str:
    """``ros2 node info``'s shape: the name, then each section with one ``name: types`` line per
    entry (an empty section prints an empty line, as ros2cli's)."""
    lines = [full_name]
    for title in SECTIONS:
        lines.append(f'  {title}:')
        entries = sorted(sections.get(title, ()))
        lines += [f'    {name}: {", ".join(types)}' for name, types in entries] or ['']
    return '\n'.join(lines)


def build_verb_parsers() -> dict[str, StrictParser]:
    ls = node_list_parser()
    info = StrictParser(prog='node info', description='Output information about a node.')
    info.add_argument('node_name', help='full name, e.g. /lab1/env_node')
    info.add_argument('--include-hidden', action='store_true',
                      help='also hidden topics, services and actions')
    add_discovery_options(info)
    return {'list': ls, 'info': info}


def list_nodes(node: GraphTool, args) -> int:
    node.settle(args.settle, args.min_wait, args.max_wait)
    return print_node_list(node.snapshot(), args)


def node_info(node: GraphTool, args) -> int:
    full_name = '/' + args.node_name.lstrip('/')
    node.settle(args.settle, args.min_wait, args.max_wait)
    if full_name not in node.node_names(include_hidden=True):
        print(f"Unable to find node '{args.node_name}'", file=sys.stderr)
        return 1
    name, namespace = split_node_name(full_name)
    queries = (node.get_subscriber_names_and_types_by_node,
               node.get_publisher_names_and_types_by_node,
               node.get_service_names_and_types_by_node,
               node.get_client_names_and_types_by_node,
               lambda n, ns: get_action_server_names_and_types_by_node(node, n, ns),
               lambda n, ns: get_action_client_names_and_types_by_node(node, n, ns))
    sections = {title: [(topic, types) for topic, types in query(name, namespace)
                        if args.include_hidden or not is_hidden(topic)]
                for title, query in zip(SECTIONS, queries)}
    print(format_node_info(full_name, sections))
    return 0


VERBS = {'list': list_nodes, 'info': node_info}


def parse_args(argv):
    return parse_verb('node', __doc__, build_verb_parsers(), argv)


def main(argv=None) -> int:
    args, ros_args = parse_args(sys.argv[1:] if argv is None else argv)
    return run_tool('node', VERBS[args.verb], args, ros_args, '_node_tool')


if __name__ == '__main__':
    raise SystemExit(main())
