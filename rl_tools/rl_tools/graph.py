"""The light half of the graph verbs: strict parsers, the graph as a snapshot, and the verbs
that list it (``topic list``, ``node list``, ``service list``, the names of ``param list``).
Nothing here imports rclpy, so that a call the graph daemon answers (rl_tools.daemon) costs no
more than the interpreter's start."""
from __future__ import annotations

import argparse
import re
import sys

from rl_core.strict_parser import StrictParser

SETTLE = 1.5       # seconds without a change in the graph before it counts as settled
# A participant that existed before ours answers our announcement at once, and the answer
# arrives (strace: within 10 ms, while ours is still starting), but often ours does not take it
# in. Then the other is found only at its next announcement, which it sends 3 s after it found
# us, and its endpoints and node names follow a few tenths of a second later. The graph cannot
# count as settled before that, with a margin for a loaded host.
MIN_WAIT = 4.0
MAX_WAIT = 15.0    # seconds at most spent waiting for that

# ``ros2 param list --param-type``'s names of rcl_interfaces/msg/ParameterType's values.
PARAMETER_TYPE_NAMES = {0: 'not set', 1: 'boolean', 2: 'integer', 3: 'double', 4: 'string',
                        5: 'byte array', 6: 'boolean array', 7: 'integer array',
                        8: 'double array', 9: 'string array'}


def print_names(names, count: bool) -> int:
    """What a ros2cli list or find verb prints: with ``-c`` the number of names, else one name
    a line. Returns the exit code (0)."""
    if count:
        print(len(names))
    else:
        for name in names:
            print(name)
    return 0


def is_hidden(name: str) -> bool:
    """ROS's rule (rclpy.topic_or_service_is_hidden): a part of the name starts with ``_``."""
    return any(token.startswith('_') for token in name.split('/'))


def at_least(kind, low, *, strict: bool = False):
    """An argparse type: ``kind`` of the text, refused below ``low`` (at ``low`` too when
    ``strict``)."""
    def check(text):
        value = kind(text)
        if value < low or (strict and value == low):
            raise argparse.ArgumentTypeError(
                f'must be {"above" if strict else "at least"} {low}, got {text}')
        return value
    check.__name__ = kind.__name__
    return check


def non_negative(kind):
    return at_least(kind, 0)


def positive(kind):
    return at_least(kind, 0, strict=True)


def add_hidden_option(parser, kind: str) -> None:
    """``--include-hidden-topics`` (``kind`` 'topics') or ``--include-hidden-services``."""
    parser.add_argument(f'--include-hidden-{kind}', action='store_true',
                        help=f'consider hidden {kind} (a name part starting with _) as well')


def add_discovery_options(parser) -> None:
    parser.add_argument('--settle', type=non_negative(float), default=SETTLE,
                        help='seconds without a change in the graph before it is taken as '
                             f'complete (default {SETTLE:g})')
    parser.add_argument('--min-wait', '--spin-time', dest='min_wait',
                        type=non_negative(float), default=MIN_WAIT,
                        help='seconds at least to look at the graph: running nodes may be '
                             'discovered only at their next announcement, 3 s after they '
                             f'found this tool (default {MIN_WAIT:g}; the daemon counts them '
                             'from its own start)')
    parser.add_argument('--max-wait', type=non_negative(float), default=MAX_WAIT,
                        help=f'seconds at most to wait for a settled graph (default '
                             f'{MAX_WAIT:g})')
    add_no_daemon_option(parser)


def add_no_daemon_option(parser) -> None:
    parser.add_argument('--no-daemon', action='store_true',
                        help='discover the graph in this call: neither ask the graph daemon '
                             'nor start it')


class GraphSnapshot:
    """What a participant sees of the graph at one moment: each topic with its types and its
    publisher and subscription counts, each node, each service. (A plain class: dataclasses
    would cost a warm call a tenth of its import time.)"""
    __slots__ = ('topics', 'nodes', 'services')

    def __init__(self, topics: tuple, nodes: tuple, services: tuple):
        self.topics = topics       # (name, (type, ...), publishers, subscriptions)
        self.nodes = nodes         # (name, namespace)
        self.services = services   # (name, (type, ...))

    def __eq__(self, other) -> bool:
        return isinstance(other, GraphSnapshot) and (
            self.topics, self.nodes, self.services) == (other.topics, other.nodes,
                                                        other.services)

    def __repr__(self) -> str:
        return f'GraphSnapshot({self.topics!r}, {self.nodes!r}, {self.services!r})'

    @classmethod
    def from_lists(cls, topics, nodes, services) -> 'GraphSnapshot':
        return cls(tuple(sorted((n, tuple(t), p, s) for n, t, p, s in topics)),
                   tuple(sorted((n, ns) for n, ns in nodes)),
                   tuple(sorted((n, tuple(t)) for n, t in services)))

    def topic_names_and_types(self, include_hidden: bool) -> list[tuple[str, tuple]]:
        return [(name, types) for name, types, _, _ in self.topics
                if include_hidden or not is_hidden(name)]

    def count_publishers(self, topic: str) -> int:
        return sum(p for name, _, p, _ in self.topics if name == topic)

    def count_subscribers(self, topic: str) -> int:
        return sum(s for name, _, _, s in self.topics if name == topic)

    def node_names(self, include_hidden: bool = False) -> list[str]:
        """The full names (``/ns/name``) of the graph's nodes, sorted; a hidden node's name
        starts with ``_``."""
        return sorted(f'{namespace.rstrip("/")}/{name}' for name, namespace in self.nodes
                      if include_hidden or not name.startswith('_'))

    def service_names_and_types(self, include_hidden: bool) -> list[tuple[str, tuple]]:
        return [(name, types) for name, types in self.services
                if include_hidden or not is_hidden(name)]


# --- the list verbs: (parser, printer over a snapshot) ---

def topic_list_parser() -> StrictParser:
    ls = StrictParser(prog='topic list', description='Output a list of available topics.')
    ls.add_argument('-t', '--show-types', action='store_true', help='also show the types')
    ls.add_argument('-c', '--count-topics', action='store_true',
                    help='only print the number of topics')
    add_hidden_option(ls, 'topics')
    ls.add_argument('-v', '--verbose', action='store_true',
                    help='published and subscribed topics, with their types and counts')
    add_discovery_options(ls)
    return ls


def print_topic_list(graph: GraphSnapshot, args) -> int:
    topics = graph.topic_names_and_types(args.include_hidden_topics)
    if args.count_topics:
        print(len(topics))
    elif args.verbose:
        for title, count, word in (('Published', graph.count_publishers, 'publisher'),
                                   ('Subscribed', graph.count_subscribers, 'subscriber')):
            print(f'{title} topics:')
            for name, types in topics:
                if n := count(name):
                    print(f' * {name} [{", ".join(types)}] {n} {word}{"s" if n > 1 else ""}')
            print()
    else:
        for name, types in topics:
            print(f'{name} [{", ".join(types)}]' if args.show_types else name)
    return 0


def node_list_parser() -> StrictParser:
    ls = StrictParser(prog='node list', description='Output a list of available nodes.')
    ls.add_argument('-a', '--all', action='store_true', help='also hidden nodes (_name)')
    ls.add_argument('-c', '--count-nodes', action='store_true',
                    help='only print the number of nodes')
    add_discovery_options(ls)
    return ls


def print_node_list(graph: GraphSnapshot, args) -> int:
    names = graph.node_names(include_hidden=args.all)
    if args.count_nodes:
        print(len(names))
        return 0
    if len(set(names)) < len(names):
        print('WARNING: Be aware that there are nodes in the graph that share an exact name, '
              'which can have unintended side effects.', file=sys.stderr)
    for name in names:
        print(name)
    return 0


def service_list_parser() -> StrictParser:
    ls = StrictParser(prog='service list', description='Output a list of available services.')
    ls.add_argument('-t', '--show-types', action='store_true', help='also show the types')
    ls.add_argument('-c', '--count-services', action='store_true',
                    help='only print the number of services')
    add_hidden_option(ls, 'services')
    add_discovery_options(ls)
    return ls


def print_service_list(graph: GraphSnapshot, args) -> int:
    services = graph.service_names_and_types(args.include_hidden_services)
    if args.count_services:
        print(len(services))
        return 0
    for name, types in services:
        print(f'{name} [{", ".join(types)}]' if args.show_types else name)
    return 0


def param_list_parser() -> StrictParser:
    ls = StrictParser(prog='param list', description='Output a list of available parameters.')
    ls.add_argument('node_name', nargs='?', help='full name of the node, e.g. /lab1/agent_node')
    ls.add_argument('--include-hidden-nodes', action='store_true',
                    help='consider hidden nodes as well')
    ls.add_argument('--filter', help='only parameters whose name matches this regex')
    ls.add_argument('--param-prefixes', nargs='+', default=[],
                    help='only parameters with these prefixes')
    ls.add_argument('--param-type', action='store_true', help='also print the types')
    add_discovery_options(ls)
    return ls


def absolute(name: str) -> str:
    return '/' + name.lstrip('/')


def print_param_list(graph: GraphSnapshot, args, parameters) -> int:
    """``parameters(full_name, prefixes, with_types)``: (the node's parameter names, their
    types by name (with_types) or {}), or None when its parameter services do not answer."""
    names = graph.node_names(include_hidden=args.include_hidden_nodes)
    if args.node_name:
        if absolute(args.node_name) not in names:
            print('Node not found', file=sys.stderr)
            return 1
        names = [absolute(args.node_name)]
    pattern = re.compile(args.filter) if args.filter else None
    for full_name in names:
        answer = parameters(full_name, args.param_prefixes, args.param_type)
        if answer is None:
            print(f'Wait for service timed out waiting for parameter services for node '
                  f'{full_name}')
            continue
        found, types = answer
        found = [n for n in sorted(found) if pattern is None or pattern.match(n)]
        if not args.node_name and found:
            print(f'{full_name}:')
        for name in found:
            print(f'  {name} (type: {PARAMETER_TYPE_NAMES.get(types.get(name), "not set")})'
                  if args.param_type else f'  {name}')
    return 0
