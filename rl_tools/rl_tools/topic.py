"""``topic list | echo TOPIC | hz TOPIC``: live topic inspection without ros2cli.

Like ``ros2 topic``: ``list -t`` shows types; ``echo`` subscribes with a QoS compatible with
the publishers (latched topics are received as latched) and prints each message, a 2-D
MultiArray of the contract as a labelled table; ``hz`` prints the rate once a second.
"""
from __future__ import annotations

import argparse
import importlib
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions


def import_type(type_name: str):
    """'std_msgs/msg/String' -> the message class."""
    package, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


def format_message(msg, indent: int = 0) -> str:
    pad = '  ' * indent
    dims = getattr(getattr(msg, 'layout', None), 'dim', None)
    if dims is not None and len(dims) == 2:
        rows, cols = dims[0].size, dims[1].size
        data = list(msg.data)
        lines = [f'{pad}{dims[0].label} x [{dims[1].label}]']
        for r in range(rows):
            lines.append(pad + '  ' + ' '.join(f'{v:g}' for v in data[r * cols:(r + 1) * cols]))
        return '\n'.join(lines)
    if not hasattr(msg, 'get_fields_and_field_types'):
        return f'{pad}{msg!r}'
    lines = []
    for field in msg.get_fields_and_field_types():
        value = getattr(msg, field)
        if hasattr(value, 'get_fields_and_field_types'):
            lines.append(f'{pad}{field}:')
            lines.append(format_message(value, indent + 1))
        elif isinstance(value, (list, tuple)) and value and hasattr(
                value[0], 'get_fields_and_field_types'):
            lines.append(f'{pad}{field}:')
            for item in value:
                lines.append(f'{pad}- ' + format_message(item, indent + 1).lstrip())
        else:
            text = list(value) if hasattr(value, 'typecode') else value
            if isinstance(text, bytes) and len(text) == 1:
                text = text[0]  # a ROS byte/octet field, such as DiagnosticStatus.level
            lines.append(f'{pad}{field}: {text!r}' if isinstance(text, str)
                         else f'{pad}{field}: {text}')
    return '\n'.join(lines)


class TopicTool(Node):

    def __init__(self):
        super().__init__('topic_tool')

    def wait_for_type(self, topic: str, timeout: float = 5.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for name, types in self.get_topic_names_and_types():
                if name == topic:
                    return types[0]
            rclpy.spin_once(self, timeout_sec=0.1)
        raise SystemExit(f'topic: {topic} is not published (waited {timeout:.0f} s)')

    def compatible_qos(self, topic: str) -> QoSProfile:
        infos = self.get_publishers_info_by_topic(topic)
        latched = any(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                      for i in infos)
        reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
        return QoSProfile(depth=1000 if latched else 100,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                          else DurabilityPolicy.VOLATILE,
                          reliability=ReliabilityPolicy.RELIABLE if reliable
                          else ReliabilityPolicy.BEST_EFFORT)


def resolve(node: Node, topic: str) -> str:
    return node.resolve_topic_name(topic)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog='topic', description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest='verb', required=True)
    ls = sub.add_parser('list', help='topics of the graph')
    ls.add_argument('-t', '--show-types', action='store_true')
    echo = sub.add_parser('echo', help='print messages of a topic')
    echo.add_argument('topic')
    echo.add_argument('--once', action='store_true')
    echo.add_argument('-n', '--count', type=int, default=0, help='stop after N messages')
    hz = sub.add_parser('hz', help='message rate of a topic')
    hz.add_argument('topic')
    hz.add_argument('--window', type=float, default=1.0)
    args, ros_args = p.parse_known_args(sys.argv[1:] if argv is None else argv)

    rclpy.init(args=['topic'] + ros_args, signal_handler_options=SignalHandlerOptions.NO)
    node = TopicTool()
    try:
        if args.verb == 'list':
            deadline = time.monotonic() + 1.5  # let discovery settle
            while time.monotonic() < deadline:
                rclpy.spin_once(node, timeout_sec=0.1)
            for name, types in sorted(node.get_topic_names_and_types()):
                print(f'{name} [{", ".join(types)}]' if args.show_types else name)
            return 0
        topic = resolve(node, args.topic)
        msg_type = import_type(node.wait_for_type(topic))
        count, stamps = 0, []
        limit = 1 if getattr(args, 'once', False) else getattr(args, 'count', 0)

        def on_message(msg):
            nonlocal count
            count += 1
            if args.verb == 'echo':
                print(format_message(msg) + '\n---', flush=True)
            else:
                stamps.append(time.monotonic())

        node.create_subscription(msg_type, topic, on_message, node.compatible_qos(topic))
        last_report = time.monotonic()
        while not (limit and count >= limit):
            rclpy.spin_once(node, timeout_sec=0.1)
            now = time.monotonic()
            if args.verb == 'hz' and now - last_report >= args.window:
                recent = [t for t in stamps if t > now - args.window]
                print(f'{topic}: {len(recent) / args.window:.1f} Hz ({count} messages)',
                      flush=True)
                stamps[:] = recent
                last_report = now
        return 0
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    raise SystemExit(main())
