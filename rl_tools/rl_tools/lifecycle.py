"""lifecycle VERB ...: ``ros2 lifecycle nodes/get/set/list`` without ros2cli, through the
managed nodes' own lifecycle services (lifecycle_msgs GetState, ChangeState,
GetAvailableTransitions), with ros2cli's flags and output shapes (docs/tools.md).

  nodes [-a] [-c]             the nodes that have a lifecycle
  get [NODE]                  the current state: ``active [3]`` (every node's without NODE)
  set NODE TRANSITION         a transition by label (configure, activate, ...) or id
  list NODE [-a]              the transitions available now (-a: every one of the node)

As the other verbs, they ask the graph daemon first (rl_tools.front; its clients have long
matched the nodes' services); this module is the path without it, with a node of the call's
own, and the one definition of the services' requests and answers, which the daemon uses too.
"""
from __future__ import annotations

import sys

import rclpy
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetAvailableTransitions, GetState

from rl_tools.cli import GraphTool, parse_verb, run_tool
from rl_tools.lifecycle_verbs import VERBS, build_verb_parsers, no_answer, no_service

SERVICE_WAIT = 5.0    # seconds to wait for a node's lifecycle service, and for its answer


def state_of(response) -> dict:
    return {'id': response.current_state.id, 'label': response.current_state.label}


def transitions_of(response) -> list[dict]:
    return [{'id': t.transition.id, 'label': t.transition.label,
             'start': t.start_state.label, 'goal': t.goal_state.label}
            for t in response.available_transitions]


# service -> (type, the request for a transition id, the answer as plain data)
SERVICES = {
    'get_state': (GetState, lambda _: GetState.Request(), state_of),
    'get_available_transitions': (GetAvailableTransitions,
                                  lambda _: GetAvailableTransitions.Request(), transitions_of),
    'get_transition_graph': (GetAvailableTransitions,
                             lambda _: GetAvailableTransitions.Request(), transitions_of),
    'change_state': (ChangeState,
                     lambda transition_id: ChangeState.Request(
                         transition=Transition(id=transition_id)),
                     lambda response: bool(response.success)),
}


class DirectLifecycle:
    """The lifecycle access (rl_tools.lifecycle_verbs) of a call without the daemon."""

    def __init__(self, node: GraphTool):
        self.node = node

    def graph(self, args):
        self.node.settle(args.settle, args.min_wait, args.max_wait)
        return self.node.snapshot()

    def wait_for_node(self, full_name: str, timeout: float) -> bool:
        return self.node.wait_for_node(full_name, timeout)

    def call(self, full_name: str, service: str, transition_id: int | None = None):
        srv_type, make_request, answer = SERVICES[service]
        client = self.node.create_client(srv_type, f'{full_name}/{service}')
        try:
            if not client.wait_for_service(timeout_sec=SERVICE_WAIT):
                raise no_service(full_name, service)
            future = client.call_async(make_request(transition_id))
            rclpy.spin_until_future_complete(self.node, future, timeout_sec=SERVICE_WAIT)
            if not future.done():
                raise no_answer(full_name, SERVICE_WAIT)
            return answer(future.result())
        finally:
            self.node.destroy_client(client)


def parse_args(argv):
    return parse_verb('lifecycle', __doc__, build_verb_parsers(), argv)


def main(argv=None) -> int:
    args, ros_args = parse_args(sys.argv[1:] if argv is None else argv)
    return run_tool('lifecycle', lambda node, a: VERBS[a.verb](DirectLifecycle(node), a),
                    args, ros_args, '_lifecycle_tool')


if __name__ == '__main__':
    raise SystemExit(main())
