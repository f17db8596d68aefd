"""lifecycle VERB ...: ``ros2 lifecycle nodes/get/set/list`` without ros2cli, through the
managed nodes' own lifecycle services (lifecycle_msgs GetState, ChangeState,
GetAvailableTransitions), with ros2cli's flags and output shapes (docs/tools.md).

  nodes [-a] [-c]             the nodes that have a lifecycle
  get [NODE]                  the current state: ``active [3]`` (every node's without NODE)
  set NODE TRANSITION         a transition by label (configure, activate, ...) or id
  list NODE [-a]              the transitions available now (-a: every one of the node)
"""
from __future__ import annotations

import sys

import rclpy
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetAvailableTransitions, GetState

from rl_tools.cli import GraphTool, parse_verb, run_tool
from rl_tools.graph import StrictParser, absolute, add_discovery_options

SERVICE_WAIT = 5.0    # seconds to wait for a node's lifecycle service, and for its answer
NODE_WAIT = 10.0      # seconds a verb waits for its node to appear
GET_STATE_TYPE = 'lifecycle_msgs/srv/GetState'


def format_transitions(transitions) -> str:
    """``ros2 lifecycle list``'s lines for TransitionDescriptions."""
    return '\n'.join(f'- {t.transition.label} [{t.transition.id}]\n'
                     f'\tStart: {t.start_state.label}\n\tGoal: {t.goal_state.label}'
                     for t in transitions)


def find_transition(transitions, wanted: str):
    """The Transition of ``transitions`` (TransitionDescriptions) whose label, or else id, is
    ``wanted``; None if none is."""
    for match in (lambda t: t.label == wanted, lambda t: str(t.id) == wanted):
        for description in transitions:
            if match(description.transition):
                return description.transition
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
    for parser in (get, put, ls):
        parser.add_argument('--timeout', type=float, default=NODE_WAIT, metavar='N',
                            help=f'seconds to wait for the node to appear (default '
                                 f'{NODE_WAIT:g})')
    return {'nodes': nodes, 'get': get, 'set': put, 'list': ls}


def call(node: GraphTool, full_name: str, service: str, srv_type, request):
    client = node.create_client(srv_type, f'{full_name}/{service}')
    try:
        if not client.wait_for_service(timeout_sec=SERVICE_WAIT):
            raise SystemExit(f'Node {full_name} has no {service} service: not a managed node')
        future = client.call_async(request)
        rclpy.spin_until_future_complete(node, future, timeout_sec=SERVICE_WAIT)
        if not future.done():
            raise SystemExit(f"Exception while calling service of node '{full_name}': no "
                             f'answer within {SERVICE_WAIT:g} s')
        return future.result()
    finally:
        node.destroy_client(client)


def lifecycle_nodes(node: GraphTool, include_hidden: bool) -> list[str]:
    """The nodes that serve ``~/get_state``, by full name."""
    names = node.snapshot().node_names(include_hidden)
    services = {name for name, types in node.get_service_names_and_types()
                if GET_STATE_TYPE in types}
    return [name for name in names if f'{name}/get_state' in services]


def list_nodes(node: GraphTool, args) -> int:
    node.settle(args.settle, args.min_wait, args.max_wait)
    names = lifecycle_nodes(node, args.all)
    if args.count_nodes:
        print(len(names))
    else:
        for name in names:
            print(name)
    return 0


def get_state(node: GraphTool, args) -> int:
    if args.node_name:   # one node: on as soon as it appears
        names = [absolute(args.node_name)]
        if not node.wait_for_node(names[0], args.timeout):
            print('Node not found', file=sys.stderr)
            return 1
    else:
        node.settle(args.settle, args.min_wait, args.max_wait)
        names = lifecycle_nodes(node, args.include_hidden_nodes)
    for full_name in names:
        state = call(node, full_name, 'get_state', GetState, GetState.Request()).current_state
        prefix = '' if args.node_name else f'{full_name}: '
        print(f'{prefix}{state.label} [{state.id}]')
    return 0


def transitions_of(node: GraphTool, full_name: str, every: bool):
    service = 'get_transition_graph' if every else 'get_available_transitions'
    return call(node, full_name, service, GetAvailableTransitions,
                GetAvailableTransitions.Request()).available_transitions


def set_state(node: GraphTool, args) -> int:
    full_name = absolute(args.node_name)
    if not node.wait_for_node(full_name, args.timeout):
        print('Node not found', file=sys.stderr)
        return 1
    transitions = transitions_of(node, full_name, every=False)
    transition = find_transition(transitions, args.transition)
    if transition is None:
        print('Unknown transition requested, available ones are:' + ''.join(
            f'\n- {t.transition.label} [{t.transition.id}]' for t in transitions),
            file=sys.stderr)
        return 1
    result = call(node, full_name, 'change_state', ChangeState,
                  ChangeState.Request(transition=Transition(id=transition.id)))
    if result.success:
        print('Transitioning successful')
        return 0
    print('Transitioning failed', file=sys.stderr)
    return 1


def list_transitions(node: GraphTool, args) -> int:
    full_name = absolute(args.node_name)
    if not node.wait_for_node(full_name, args.timeout):
        print('Node not found', file=sys.stderr)
        return 1
    text = format_transitions(transitions_of(node, full_name, every=args.all))
    if text:
        print(text)
    return 0


VERBS = {'nodes': list_nodes, 'get': get_state, 'set': set_state, 'list': list_transitions}


def parse_args(argv):
    return parse_verb('lifecycle', __doc__, build_verb_parsers(), argv)


def main(argv=None) -> int:
    args, ros_args = parse_args(sys.argv[1:] if argv is None else argv)
    return run_tool('lifecycle', VERBS[args.verb], args, ros_args, '_lifecycle_tool')


if __name__ == '__main__':
    raise SystemExit(main())
