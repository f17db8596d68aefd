"""The tools' entry points: a list verb (``topic list``, ``node list``, ``service list``,
``param list``) is answered by the graph daemon when one runs (rl_tools.daemon), before rclpy is
even imported; anything else, or no daemon, goes to the tool's module, which discovers the
graph itself (and the daemon is started for the next call, as ros2cli does)."""
from __future__ import annotations

import importlib
import sys

from rl_tools import daemon, graph

LIST_VERBS = {'topic': (graph.topic_list_parser, graph.print_topic_list),
              'node': (graph.node_list_parser, graph.print_node_list),
              'service': (graph.service_list_parser, graph.print_service_list),
              'param': (graph.param_list_parser, None)}


def answer_from_daemon(tool: str, argv: list[str]) -> int | None:
    """The exit code of ``tool list ...`` answered by the daemon; None when it cannot be (not a
    list verb, ROS arguments given, --no-daemon, no daemon answering)."""
    if argv[:1] != ['list'] or '--ros-args' in argv or tool not in LIST_VERBS:
        return None
    parser, printer = LIST_VERBS[tool]
    args = parser().parse_args(argv[1:])
    snapshot = daemon.ask_graph(args)
    if snapshot is None:
        return None
    if tool == 'param':
        return graph.print_param_list(snapshot, args,
                                      daemon.daemon_parameters(daemon.domain_id()))
    return printer(snapshot, args)


def run(tool: str) -> int:
    argv = sys.argv[1:]
    code = answer_from_daemon(tool, argv)
    if code is not None:
        return code
    return importlib.import_module(f'rl_tools.{tool}').main(argv)


def topic() -> int:
    return run('topic')


def node() -> int:
    return run('node')


def service() -> int:
    return run('service')


def param() -> int:
    return run('param')


if __name__ == '__main__':
    raise SystemExit(run(sys.argv.pop(1)))
