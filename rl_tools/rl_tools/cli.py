"""What the ros2cli stand-ins share: the graph node that waits for a settled graph, and the run
of a verb with ROS started and always shut down (the light half, rclpy-free, is
rl_tools.graph)."""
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

from rl_runtime.command_line import split_ros_args
from rl_runtime.node_main import install_stop_signals
from rl_runtime.qos_profiles import adapt_request_to_offers, from_rclpy, to_rclpy
from rl_tools.graph import GraphSnapshot, StrictParser

TYPE_WAIT = 5.0    # seconds at least a verb waits for its topic to appear
POLL = 0.1


class GraphTool(Node):

    def __init__(self, name: str):
        # No parameter services: the tool is not one of the nodes it lists.
        super().__init__(name, start_parameter_services=False)

    def snapshot(self) -> GraphSnapshot:
        """What the tool can see of the graph now (a late participant's endpoints often join
        topics already known: the counts tell)."""
        return GraphSnapshot.from_lists(
            [(name, types, self.count_publishers(name), self.count_subscribers(name))
             for name, types in self.get_topic_names_and_types()],
            self.get_node_names_and_namespaces(), self.get_service_names_and_types())

    def settle(self, settle: float, min_wait: float, max_wait: float) -> None:
        """Spins until the graph has not changed for ``settle`` seconds and at least
        ``min_wait`` have passed, ``max_wait`` at most (a node still starting adds its topics
        late; one that runs already may be discovered only at its next announcement)."""
        start = last_change = time.monotonic()
        seen = self.snapshot()
        while True:
            now = time.monotonic()
            if now - start >= max_wait or (now - start >= min_wait
                                           and now - last_change >= settle):
                return
            rclpy.spin_once(self, timeout_sec=POLL)
            current = self.snapshot()
            if current != seen:
                seen, last_change = current, time.monotonic()

    def node_names(self, include_hidden: bool = False) -> list[str]:
        return GraphSnapshot.from_lists([], self.get_node_names_and_namespaces(), []) \
            .node_names(include_hidden)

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
