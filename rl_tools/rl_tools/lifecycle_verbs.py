"""The light half of ``lifecycle``: its parsers, its output, and its verbs over a *lifecycle
access*, which the graph daemon gives (rl_tools.daemon.DaemonLifecycle: no rclpy in the call)
or the call's own node (rl_tools.lifecycle.DirectLifecycle). An access has

  graph(args)                        the graph, once settled (``--settle``, ``--min-wait``, ...)
  wait_for_node(full_name, timeout)  whether the node appeared within ``timeout`` seconds
  call(full_name, service, transition_id=None)
                                     the answer of the node's lifecycle service: ``get_state``
                                     {'id', 'label'}; ``get_available_transitions`` and
                                     ``get_transition_graph`` [{'id', 'label', 'start',
                                     'goal'}]; ``change_state`` whether it succeeded.
                                     CallFailed when the node has no such service or does
                                     not answer.
"""
from __future__ import annotations

import sys

from rl_tools.graph import (GraphSnapshot, StrictParser, absolute, add_discovery_options,
                            add_no_daemon_option, print_names)

NODE_WAIT = 10.0      # seconds a verb waits for its node to appear
GET_STATE_TYPE = 'lifecycle_msgs/srv/GetState'


def lifecycle_node_names(graph: GraphSnapshot, include_hidden: bool) -> list[str]:
    """The nodes that serve ``~/get_state`` (lifecycle_msgs GetState), by full name."""
    services = {name for name, types in graph.services if GET_STATE_TYPE in types}
    return [name for name in graph.node_names(include_hidden)
            if f'{name}/get_state' in services]


class CallFailed(Exception):
    """A node's lifecycle service was not called, or did not answer: ros2cli's line for it
    (``str``)."""

    def __init__(self, full_name: str, why: str):
        super().__init__(f"Exception while calling service of node '{full_name}': {why}")


def no_service(full_name: str, service: str) -> CallFailed:
    return CallFailed(full_name, f'it has no {service} service (not a managed node)')


def no_answer(full_name: str, seconds: float) -> CallFailed:
    return CallFailed(full_name, f'no answer within {seconds:g} s')


def format_transitions(transitions) -> str:
    """``ros2 lifecycle list``'s lines."""
    return '\n'.join(f'- {t["label"]} [{t["id"]}]\n\tStart: {t["start"]}\n\tGoal: {t["goal"]}'
                     for t in transitions)


def find_transition(transitions, wanted: str):
    """The transition of ``transitions`` whose label, or else id, is ``wanted``; None if none
    is (ros2cli's rule)."""
    for match in (lambda t: t['label'] == wanted, lambda t: str(t['id']) == wanted):
        for transition in transitions:
            if match(transition):
                return transition
    return None


def build_verb_parsers() -> dict[str, StrictParser]:
    nodes = StrictParser(prog='lifecycle nodes', description='Output a list of nodes with '
                                                             'lifecycle.')
    nodes.add_argument('-a', '--all', action='store_true', help='also hidden nodes')
    nodes.add_argument('-c', '--count-nodes', action='store_true',
                       help='only print the number of nodes')
    add_discovery_options(nodes)
    get = StrictParser(prog='lifecycle get', description='Get lifecycle state.')
    get.add_argument('node_name', nargs='?', help='full name of the node (default: every one)')
    get.add_argument('--include-hidden-nodes', action='store_true',
                     help='consider hidden nodes as well')
    add_discovery_options(get)   # without NODE: every node's, once the graph has settled
    put = StrictParser(prog='lifecycle set', description='Trigger lifecycle state transition.')
    put.add_argument('node_name', help='full name of the node, e.g. /lab1/env_node')
    put.add_argument('transition', help='label (configure, activate, deactivate, cleanup, '
                                        'shutdown) or id')
    put.add_argument('--include-hidden-nodes', action='store_true',
                     help='consider hidden nodes as well')
    ls = StrictParser(prog='lifecycle list', description='Output a list of available '
                                                         'transitions.')
    ls.add_argument('node_name', help='full name of the node')
    ls.add_argument('--include-hidden-nodes', action='store_true',
                    help='consider hidden nodes as well')
    ls.add_argument('-a', '--all', action='store_true',
                    help='every transition of the node, not only those available now')
    get.add_argument('--timeout', type=float, default=NODE_WAIT, metavar='N',
                     help=f'seconds to wait for the node to appear (default {NODE_WAIT:g})')
    for parser in (put, ls):   # ros2cli's --spin-time: how long discovery may take
        parser.add_argument('--timeout', '--spin-time', dest='timeout', type=float,
                            default=NODE_WAIT, metavar='N',
                            help=f'seconds to wait for the node to appear (default '
                                 f'{NODE_WAIT:g})')
        add_no_daemon_option(parser)
    return {'nodes': nodes, 'get': get, 'set': put, 'list': ls}


def list_nodes(access, args) -> int:
    names = lifecycle_node_names(access.graph(args), args.all)
    return print_names(names, args.count_nodes)


def found(access, node_name: str, timeout: float) -> str | None:
    """The node's full name once it appeared; None (``Node not found`` printed) if not."""
    full_name = absolute(node_name)
    if access.wait_for_node(full_name, timeout):
        return full_name
    print('Node not found', file=sys.stderr)
    return None


def get_state(access, args) -> int:
    if args.node_name:   # one node: on as soon as it appears
        names = [found(access, args.node_name, args.timeout)]
        if names[0] is None:
            return 1
    else:
        names = lifecycle_node_names(access.graph(args), args.include_hidden_nodes)
    for full_name in names:
        try:
            state = access.call(full_name, 'get_state')
        except CallFailed as exc:   # as ros2cli: said, and the other nodes' states given
            print(exc, file=sys.stderr)
            if args.node_name:
                return 1
            continue
        prefix = '' if args.node_name else f'{full_name}: '
        print(f'{prefix}{state["label"]} [{state["id"]}]')
    return 0


def failing_call(verb):
    """``verb``, with a failed call said on stderr and exit code 1 (ros2cli's)."""
    def run(access, args) -> int:
        try:
            return verb(access, args)
        except CallFailed as exc:
            print(exc, file=sys.stderr)
            return 1
    return run


@failing_call
def set_state(access, args) -> int:
    full_name = found(access, args.node_name, args.timeout)
    if full_name is None:
        return 1
    transitions = access.call(full_name, 'get_available_transitions')
    transition = find_transition(transitions, args.transition)
    if transition is None:
        print('Unknown transition requested, available ones are:' + ''.join(
            f'\n- {t["label"]} [{t["id"]}]' for t in transitions), file=sys.stderr)
        return 1
    if access.call(full_name, 'change_state', transition['id']):
        print('Transitioning successful')
        return 0
    print('Transitioning failed', file=sys.stderr)
    return 1


@failing_call
def list_transitions(access, args) -> int:
    full_name = found(access, args.node_name, args.timeout)
    if full_name is None:
        return 1
    service = 'get_transition_graph' if args.all else 'get_available_transitions'
    text = format_transitions(access.call(full_name, service))
    if text:
        print(text)
    return 0


VERBS = {'nodes': list_nodes, 'get': get_state, 'set': set_state, 'list': list_transitions}
