"""``topic list | echo TOPIC | hz TOPIC | info TOPIC``: live topic inspection without ros2cli.

Like ``ros2 topic``:

* ``list [-t]`` waits until the graph has stopped changing (no topic, endpoint or node appeared
  or left for ``--settle`` seconds, after at least ``--min-wait`` and at most ``--max-wait`` in
  all), so a call right after start-up lists every topic, then prints the topics (``-t``: with
  their types).
* ``echo TOPIC`` subscribes with rosbag2's QoS rule (reliable / transient local only if every
  publisher is, so latched topics are received as latched) and prints each message: a batched
  MultiArray of the contract as rows under their field names, after its header values;
  ``--raw`` prints every field of the message as it is.
* ``hz TOPIC`` prints the rate every ``--window`` seconds.
* ``info TOPIC [-v]`` prints the type and the publisher and subscription counts; ``-v`` each
  endpoint with its node and QoS.
"""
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

from rl_bag.qos import adapt_request_to_offers
from rl_bag.decode import import_message_type
from rl_bag.ros_qos import from_rclpy, to_rclpy
from rl_tools.echo_format import format_endpoint, format_message

SETTLE = 1.5       # seconds without a change in the graph before it counts as settled
# A participant that existed before ours answers our announcement at once, and the answer
# arrives (strace: within 10 ms, while ours is still starting), but often ours does not take it
# in (13 of 14 starts measured, for one of the two running participants). Then the other is
# found only at its next announcement, which it sends 3 s after it found us, and its endpoints
# and node names follow 0.1-0.4 s later (measured: up to 3.44 s after our start on an idle
# machine). The graph cannot count as settled before that, with a margin for a loaded host.
MIN_WAIT = 4.0
MAX_WAIT = 15.0    # seconds at most spent waiting for that
POLL = 0.1


class TopicTool(Node):

    def __init__(self):
        super().__init__('topic_tool')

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

    def wait_for_type(self, topic: str, timeout: float = 5.0) -> str:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for name, types in self.get_topic_names_and_types():
                if name == topic:
                    return types[0]
            rclpy.spin_once(self, timeout_sec=POLL)
        raise SystemExit(f'topic: {topic} is not published (waited {timeout:.0f} s)')

    def request_qos(self, topic: str) -> QoSProfile:
        """rosbag2's subscription profile for the topic's publishers, with a history deep
        enough for a latched topic's last thousand messages."""
        request = adapt_request_to_offers(
            from_rclpy(i.qos_profile) for i in self.get_publishers_info_by_topic(topic))
        return to_rclpy(replace(request, history='keep_last',
                                depth=1000 if request.latched else 100))


def add_settle_options(parser) -> None:
    parser.add_argument('--settle', type=float, default=SETTLE,
                        help='seconds without a change in the graph before it is taken as '
                             f'complete (default {SETTLE:g})')
    parser.add_argument('--min-wait', type=float, default=MIN_WAIT,
                        help='seconds at least to look at the graph: running nodes may be '
                             'discovered only at their next announcement, 3 s after they '
                             'found this tool '
                             f'(default {MIN_WAIT:g})')
    parser.add_argument('--max-wait', type=float, default=MAX_WAIT,
                        help=f'seconds at most to wait for a settled graph (default '
                             f'{MAX_WAIT:g})')


def parse_args(argv):
    p = argparse.ArgumentParser(prog='topic', description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest='verb', required=True)
    ls = sub.add_parser('list', help='topics of the graph')
    ls.add_argument('-t', '--show-types', action='store_true')
    add_settle_options(ls)
    echo = sub.add_parser('echo', help='print messages of a topic')
    echo.add_argument('topic')
    echo.add_argument('--once', action='store_true')
    echo.add_argument('-n', '--count', type=int, default=0, help='stop after N messages')
    echo.add_argument('--raw', action='store_true',
                      help='print every field as it is, not batches as tables')
    hz = sub.add_parser('hz', help='message rate of a topic')
    hz.add_argument('topic')
    hz.add_argument('--window', type=float, default=1.0)
    info = sub.add_parser('info', help='type, publishers and subscriptions of a topic')
    info.add_argument('topic')
    info.add_argument('-v', '--verbose', action='store_true',
                      help='each endpoint with its node and QoS')
    add_settle_options(info)
    args, ros_args = p.parse_known_args(argv)
    for name in ('settle', 'min_wait', 'max_wait'):
        if getattr(args, name, 0.0) < 0:
            p.error(f'--{name.replace("_", "-")} must not be negative')
    return args, ros_args


def list_topics(node: TopicTool, args) -> None:
    node.settle(args.settle, args.min_wait, args.max_wait)
    for name, types in sorted(node.get_topic_names_and_types()):
        print(f'{name} [{", ".join(types)}]' if args.show_types else name)


def topic_info(node: TopicTool, topic: str, args) -> None:
    type_name = node.wait_for_type(topic, timeout=max(5.0, args.max_wait))
    node.settle(args.settle, args.min_wait, args.max_wait)  # every endpoint, not the first
    publishers = node.get_publishers_info_by_topic(topic)
    subscriptions = node.get_subscriptions_info_by_topic(topic)
    print(f'Type: {type_name}')
    for title, endpoints in (('Publisher', publishers), ('Subscription', subscriptions)):
        print(f'{title} count: {len(endpoints)}')
        if args.verbose:
            print()
            for info in sorted(endpoints, key=lambda i: (i.node_namespace, i.node_name)):
                print(format_endpoint(info) + '\n')


def stream(node: TopicTool, topic: str, args) -> None:
    msg_type = import_message_type(node.wait_for_type(topic))
    count, stamps = 0, []
    limit = 1 if getattr(args, 'once', False) else getattr(args, 'count', 0)

    def on_message(msg):
        nonlocal count
        count += 1
        if args.verb == 'echo':
            print(format_message(msg, raw=args.raw) + '\n---', flush=True)
        else:
            stamps.append(time.monotonic())

    node.create_subscription(msg_type, topic, on_message, node.request_qos(topic))
    last_report = time.monotonic()
    while not (limit and count >= limit):
        rclpy.spin_once(node, timeout_sec=POLL)
        now = time.monotonic()
        if args.verb == 'hz' and now - last_report >= args.window:
            recent = [t for t in stamps if t > now - args.window]
            print(f'{topic}: {len(recent) / args.window:.1f} Hz ({count} messages)', flush=True)
            stamps[:] = recent
            last_report = now


def main(argv=None) -> int:
    args, ros_args = parse_args(sys.argv[1:] if argv is None else argv)
    rclpy.init(args=['topic'] + ros_args, signal_handler_options=SignalHandlerOptions.NO)
    node = TopicTool()
    try:
        if args.verb == 'list':
            list_topics(node, args)
        elif args.verb == 'info':
            topic_info(node, node.resolve_topic_name(args.topic), args)
        else:
            stream(node, node.resolve_topic_name(args.topic), args)
        return 0
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    except BrokenPipeError:
        # The reader went away (`topic echo ... | head`): stop quietly, as ros2 does.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    raise SystemExit(main())
