"""The tools' entry points: a list verb (``topic list``, ``node list``, ``service list``,
``param list``) and every ``lifecycle`` verb are answered by the graph daemon when one runs
(rl_tools.daemon), before rclpy is even imported; anything else, or no daemon, goes to the
tool's module, which discovers the graph itself (and the daemon is started for the next call,
as ros2cli does)."""
from __future__ import annotations

import importlib
import os
import sys

from rl_tools import daemon, graph, lifecycle_verbs

LIST_VERBS = {'topic': (graph.topic_list_parser, graph.print_topic_list),
              'node': (graph.node_list_parser, graph.print_node_list),
              'service': (graph.service_list_parser, graph.print_service_list),
              'param': (graph.param_list_parser, None)}


def answer_from_daemon(tool: str, argv: list[str]) -> int | None:
    """The exit code of ``tool list ...`` or ``lifecycle VERB ...`` answered by the daemon;
    None when it cannot be (another verb, ROS arguments given, --no-daemon, no daemon
    answering)."""
    if '--ros-args' in argv:
        return None
    if tool == 'lifecycle':
        return lifecycle_from_daemon(argv)
    if argv[:1] != ['list'] or tool not in LIST_VERBS:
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


def lifecycle_from_daemon(argv: list[str]) -> int | None:
    parsers = lifecycle_verbs.build_verb_parsers()
    if argv[:1] == [] or argv[0] not in parsers:
        return None    # the tool's own parser says what is wrong
    args = parsers[argv[0]].parse_args(argv[1:])
    try:
        domain = daemon.answering(args)
    except daemon.DaemonUnavailable:
        return None
    if domain is None:
        return None
    return lifecycle_verbs.VERBS[argv[0]](daemon.DaemonLifecycle(domain), args)


def run(tool: str) -> int:
    argv = sys.argv[1:]
    try:
        try:
            code = answer_from_daemon(tool, argv)
            if code is not None:
                return code
            return importlib.import_module(f'rl_tools.{tool}').main(argv)
        finally:   # here, not at the interpreter's exit, where a failure could not be caught
            sys.stdout.flush()
    except BrokenPipeError:
        # The reader of the output has gone (``topic list | head -3``): nothing is wrong, and
        # nothing more is to be written (the interpreter's last flush would fail too).
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


def topic() -> int:
    return run('topic')


def node() -> int:
    return run('node')


def service() -> int:
    return run('service')


def param() -> int:
    return run('param')


def lifecycle() -> int:
    return run('lifecycle')


if __name__ == '__main__':
    raise SystemExit(run(sys.argv.pop(1)))
