"""What the ros2cli stand-ins share: strict parsers, the graph node that waits for a settled
graph, and the run of a verb with ROS started and always shut down."""
from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import replace

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.signals import SignalHandlerOptions
from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden

from rl_bag.bag_cli import split_ros_args
from rl_bag.qos import adapt_request_to_offers
from rl_bag.ros_qos import from_rclpy, to_rclpy
from rl_runtime.node_main import install_stop_signals

SETTLE = 1.5       # seconds without a change in the graph before it counts as settled
# A participant that existed before ours answers our announcement at once, and the answer
# arrives (strace: within 10 ms, while ours is still starting), but often ours does not take it
# in. Then the other is found only at its next announcement, which it sends 3 s after it found
# us, and its endpoints and node names follow a few tenths of a second later. The graph cannot
# count as settled before that, with a margin for a loaded host.
MIN_WAIT = 4.0
MAX_WAIT = 15.0    # seconds at most spent waiting for that
TYPE_WAIT = 5.0    # seconds at least a verb waits for its topic to appear
POLL = 0.1


class GraphTool(Node):

    def __init__(self, name: str):
        # No parameter services: the tool is not one of the nodes it lists.
        super().__init__(name, start_parameter_services=False)

    def graph(self) -> tuple:
        """What the tool can see of the graph: every topic with its types and its publisher
        and subscription counts (a late participant's endpoints often join topics already
        known), every node."""
        return (tuple(sorted((name, tuple(types), self.count_publishers(name),
                              self.count_subscribers(name))
                             for name, types in self.get_topic_names_and_types())),
                tuple(sorted(self.get_node_names_and_namespaces())))

    def settle(self, settle: float, min_wait: float, max_wait: float) -> None:
        """Spins until the graph has not changed for ``settle`` seconds and at least
        ``min_wait`` have passed, ``max_wait`` at most (a node still starting adds its topics
        late; one that runs already may be discovered only at its next announcement)."""
        start = last_change = time.monotonic()
        seen = self.graph()
        while True:
            now = time.monotonic()
            if now - start >= max_wait or (now - start >= min_wait
                                           and now - last_change >= settle):
                return
            rclpy.spin_once(self, timeout_sec=POLL)
            current = self.graph()
            if current != seen:
                seen, last_change = current, time.monotonic()

    def topics(self, include_hidden: bool) -> list[tuple[str, list[str]]]:
        return sorted((name, types) for name, types in self.get_topic_names_and_types()
                      if include_hidden or not topic_or_service_is_hidden(name))

    def service_names_and_types(self, include_hidden: bool) -> list[tuple[str, list[str]]]:
        return sorted((name, types) for name, types in self.get_service_names_and_types()
                      if include_hidden or not topic_or_service_is_hidden(name))

    def node_names(self, include_hidden: bool = False) -> list[str]:
        """The full names (``/ns/name``) of the graph's nodes, sorted; a hidden node's name
        starts with ``_``."""
        return sorted(f'{namespace.rstrip("/")}/{name}'
                      for name, namespace in self.get_node_names_and_namespaces()
                      if include_hidden or not name.startswith('_'))

    def wait_for_node(self, full_name: str, timeout: float) -> bool:
        """Whether node ``full_name`` appeared in the graph within ``timeout`` seconds."""
        deadline = time.monotonic() + timeout
        while full_name not in self.node_names(include_hidden=True):
            if time.monotonic() >= deadline:
                return False
            rclpy.spin_once(self, timeout_sec=POLL)
        return True

    def wait_for_types(self, topic: str, timeout: float = TYPE_WAIT) -> list[str] | None:
        """The topic's types once it appears in the graph; None after ``timeout`` seconds."""
        deadline = time.monotonic() + timeout
        while True:
            for name, types in self.get_topic_names_and_types():
                if name == topic:
                    return types
            if time.monotonic() >= deadline:
                return None
            rclpy.spin_once(self, timeout_sec=POLL)

    def wait_for_type(self, topic: str) -> str:
        types = self.wait_for_types(topic)
        if types is None:
            raise SystemExit(f'topic: {topic} is not published (waited {TYPE_WAIT:.0f} s)')
        return types[0]

    def request_qos(self, topic: str) -> QoSProfile:
        """rosbag2's subscription profile for the topic's publishers, with a history deep
        enough for a latched topic's last thousand messages."""
        request = adapt_request_to_offers(
            from_rclpy(i.qos_profile) for i in self.get_publishers_info_by_topic(topic))
        return to_rclpy(replace(request, history='keep_last',
                                depth=1000 if request.latched else 100))


class StrictParser(argparse.ArgumentParser):
    """Refuses what it does not know, naming the options it does."""

    def error(self, message):
        if message.startswith('unrecognized arguments'):
            supported = sorted({s for a in self._actions for s in a.option_strings})
            message += f'\n{self.prog} supports: {", ".join(supported)}'
        self.exit(2, f'{self.format_usage()}{self.prog}: error: {message}\n')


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


def add_discovery_options(parser) -> None:
    parser.add_argument('--settle', type=non_negative(float), default=SETTLE,
                        help='seconds without a change in the graph before it is taken as '
                             f'complete (default {SETTLE:g})')
    parser.add_argument('--min-wait', '--spin-time', dest='min_wait',
                        type=non_negative(float), default=MIN_WAIT,
                        help='seconds at least to look at the graph: running nodes may be '
                             'discovered only at their next announcement, 3 s after they '
                             f'found this tool (default {MIN_WAIT:g})')
    parser.add_argument('--max-wait', type=non_negative(float), default=MAX_WAIT,
                        help=f'seconds at most to wait for a settled graph (default '
                             f'{MAX_WAIT:g})')
    parser.add_argument('--no-daemon', action='store_true',
                        help='accepted for ros2cli compatibility: this tool has no daemon')


def run_tool(program: str, verb, args, ros_args: list[str], node_name: str) -> int:
    """Runs ``verb(node, args)`` with a node of its own, until it returns or is stopped
    (Ctrl-C, SIGTERM, a closed pipe), and always shuts ROS down."""
    rclpy.init(args=[program] + ros_args, signal_handler_options=SignalHandlerOptions.NO)
    install_stop_signals()   # hz, bw and pub run until stopped, also as a background job
    node = GraphTool(node_name)
    try:
        return verb(node, args)
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    except BrokenPipeError:
        # The reader went away (`topic echo ... | head`): stop quietly, as ros2 does.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def parse_verb(program: str, description: str, verbs: dict, argv) -> tuple:
    """(the verb's arguments, with ``.verb``; the ``--ros-args ...`` for rclpy), from
    ``verbs``: name -> its StrictParser."""
    own, ros_args = split_ros_args(list(argv))
    top = StrictParser(prog=program, description=description,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    top.add_argument('verb', choices=list(verbs))
    top.add_argument('arguments', nargs=argparse.REMAINDER,
                     help=f'the verb\'s arguments ({program} VERB --help lists them)')
    verb = top.parse_args(own[:1]).verb
    args = verbs[verb].parse_args(own[1:])
    args.verb = verb
    return args, ros_args
