"""topic VERB ...: live topic inspection without ros2cli, with ``ros2 topic``'s flags and
output shapes (docs/tools.md lists every verb and flag).

  list [-t] [-c] [-v] [--include-hidden-topics]   the graph's topics
  info [-v] TOPIC                                 type, publishers and subscriptions
  type TOPIC                                      the topic's type
  find [-c] TYPE                                  the topics of a type
  echo TOPIC [TYPE] [--field F] [--csv] ...       its messages (contract batches as tables)
  hz [-w N] TOPIC                                 message rate over the last N messages
  bw [-w N] TOPIC                                 bytes per second over the last N messages
  pub TOPIC TYPE [VALUES] [--once|-t N] [-r HZ]   publish a message given as YAML

A flag this tool does not support is refused (exit 2) with the list of those it does. ``list``
asks the graph daemon first (rl_tools.front); otherwise each call discovers the graph anew, so
the graph verbs wait until it has stopped changing (--settle, --min-wait or --spin-time,
--max-wait).
"""
from __future__ import annotations

import copy
import math
import sys
import time

import rclpy
from rclpy.qos import (QoSDurabilityPolicy, QoSHistoryPolicy, QoSPresetProfiles, QoSProfile,
                       QoSReliabilityPolicy)
from std_msgs.msg import String

from rl_msgs_py import codec, contract
from rl_runtime.serialized import import_message_type
from rl_tools.cli import POLL, TYPE_WAIT, GraphTool, parse_verb, run_tool
from rl_tools.graph import (StrictParser, add_discovery_options, add_hidden_option, is_hidden,
                            non_negative, positive, print_names, print_topic_list,
                            topic_list_parser)
from rl_tools.echo_format import (DEFAULT_TRUNCATE_LENGTH, EchoStyle, format_endpoint,
                                  format_message, select_field)
from rl_tools.message_values import fill_message, parse_values
from rl_tools.topic_stats import BwStats, HzStats

HZ_WINDOW = 10000     # ros2cli's defaults, in messages
BW_WINDOW = 100
REPORT_PERIOD = 1.0   # seconds between two hz / bw reports, as ros2cli


# --- arguments ---

def add_qos_options(parser, default_profile: str, what: str) -> None:
    parser.add_argument('--qos-profile', choices=QoSPresetProfiles.short_keys(),
                        help=f'preset profile to {what} with (default: {default_profile})')
    parser.set_defaults(default_qos_profile=default_profile)
    parser.add_argument('--qos-depth', metavar='N', type=non_negative(int),
                        help='queue depth (overrides the profile\'s)')
    parser.add_argument('--qos-history', choices=QoSHistoryPolicy.short_keys(),
                        help='history (overrides the profile\'s)')
    parser.add_argument('--qos-reliability', choices=QoSReliabilityPolicy.short_keys(),
                        help='reliability (overrides the profile\'s)')
    parser.add_argument('--qos-durability', choices=QoSDurabilityPolicy.short_keys(),
                        help='durability (overrides the profile\'s)')


def qos_from_options(args) -> QoSProfile:
    """The ``--qos-profile`` preset with the ``--qos-*`` overrides given."""
    profile = copy.copy(QoSPresetProfiles.get_from_short_key(   # a copy: presets are shared
        args.qos_profile or args.default_qos_profile))
    if args.qos_depth is not None:
        profile.depth = args.qos_depth
    if args.qos_history is not None:
        profile.history = QoSHistoryPolicy.get_from_short_key(args.qos_history)
    if args.qos_reliability is not None:
        profile.reliability = QoSReliabilityPolicy.get_from_short_key(args.qos_reliability)
    if args.qos_durability is not None:
        profile.durability = QoSDurabilityPolicy.get_from_short_key(args.qos_durability)
    return profile


def qos_overridden(args) -> bool:
    return any(getattr(args, name) is not None for name in (
        'qos_depth', 'qos_history', 'qos_reliability', 'qos_durability'))


def build_verb_parsers() -> dict[str, StrictParser]:
    parsers = {}

    def verb(name, help_text):
        parsers[name] = StrictParser(prog=f'topic {name}', description=help_text)
        return parsers[name]

    parsers['list'] = topic_list_parser()

    info = verb('info', 'Print information about a topic.')
    info.add_argument('topic_name')
    info.add_argument('-v', '--verbose', action='store_true',
                      help='each endpoint with its node and QoS')
    add_discovery_options(info)

    kind = verb('type', "Print a topic's type.")
    kind.add_argument('topic_name')
    add_hidden_option(kind, 'topics')

    find = verb('find', 'Output the topics of a given type.')
    find.add_argument('topic_type', help='e.g. std_msgs/msg/String')
    find.add_argument('-c', '--count-topics', action='store_true',
                      help='only print the number of topics')
    add_hidden_option(find, 'topics')
    add_discovery_options(find)

    echo = verb('echo', 'Output messages from a topic.')
    echo.add_argument('topic_name')
    echo.add_argument('message_type', nargs='?',
                      help='the type (default: the one the graph announces)')
    add_qos_options(echo, 'sensor_data', 'subscribe')
    echo.add_argument('--csv', action='store_true',
                      help='every field, recursively, on one comma-separated line')
    echo.add_argument('--field', help="print only this field; '.' selects sub-fields "
                                      "(e.g. layout.data_offset)")
    echo.add_argument('-f', '--full-length', action='store_true',
                      help='print arrays, bytes and strings in full')
    echo.add_argument('-l', '--truncate-length', type=non_negative(int),
                      default=DEFAULT_TRUNCATE_LENGTH,
                      help=f'cut arrays, bytes and strings after this many elements '
                           f'(default {DEFAULT_TRUNCATE_LENGTH})')
    echo.add_argument('--no-arr', action='store_true', help='do not print array fields')
    echo.add_argument('--no-str', action='store_true', help='do not print string fields')
    echo.add_argument('--flow-style', action='store_true', help='YAML in flow style')
    echo.add_argument('--raw', action='store_true', help='print the serialized bytes')
    echo.add_argument('--no-table', action='store_true',
                      help='print a batch of the contract as YAML, as any other message, '
                           'not as a table')
    echo.add_argument('--once', action='store_true', help='exit after the first message')
    echo.add_argument('--max-count', type=positive(int), metavar='N',
                      help='exit after N messages (not in ros2cli)')
    echo.add_argument('--timeout', type=positive(float), metavar='SECONDS',
                      help='exit after this many seconds')

    hz = verb('hz', 'Print the average publishing rate.')
    hz.add_argument('topic_name')
    hz.add_argument('-w', '--window', dest='window_size', type=positive(int),
                    default=HZ_WINDOW, metavar='WINDOW',
                    help=f'messages to compute the rate over (default {HZ_WINDOW})')
    hz.add_argument('--wall-time', action='store_true',
                    help='accepted for ros2cli compatibility: this tool always measures '
                         'wall time')

    bw = verb('bw', 'Display the bandwidth a topic uses.')
    bw.add_argument('topic')
    bw.add_argument('-w', '--window', type=positive(int), default=BW_WINDOW, metavar='WINDOW',
                    help=f'messages to compute the bandwidth over (default {BW_WINDOW})')

    pub = verb('pub', 'Publish a message to a topic.')
    pub.add_argument('topic_name')
    pub.add_argument('message_type', help='e.g. std_msgs/msg/String')
    values = pub.add_mutually_exclusive_group()
    values.add_argument('values', nargs='?', default='{}',
                        help="the message's fields as YAML (e.g. 'data: hello'); default: "
                             "every field at its default")
    values.add_argument('--stdin', action='store_true', help='read the values from stdin')
    pub.add_argument('-r', '--rate', type=positive(float), default=1.0, metavar='N',
                     help='messages per second (default 1)')
    pub.add_argument('-p', '--print', type=int, default=1, metavar='N',
                     help='print every N-th message published (0: none; default 1)')
    times = pub.add_mutually_exclusive_group()
    times.add_argument('-1', '--once', action='store_true', help='publish one message, exit')
    times.add_argument('-t', '--times', type=non_negative(int), default=0,
                       help='publish this many messages, then exit (default 0: forever)')
    pub.add_argument('-w', '--wait-matching-subscriptions', type=non_negative(int),
                     help='wait for this many matching subscriptions first (default 1 with '
                          '--once or --times, else 0)')
    pub.add_argument('--max-wait-time-secs', type=positive(float),
                     help='give up waiting for subscriptions after this many seconds')
    pub.add_argument('--keep-alive', type=positive(float), default=0.1, metavar='N',
                     help='seconds to stay after the last message (default 0.1)')
    pub.add_argument('-n', '--node-name', help='name of the publishing node')
    add_qos_options(pub, 'default', 'publish')
    return parsers


def parse_args(argv):
    """(the verb's arguments, the ``--ros-args ...`` for rclpy)."""
    return parse_verb('topic', __doc__, build_verb_parsers(), argv)


# --- verbs ---

def list_topics(node: GraphTool, args) -> int:
    node.settle(args.settle, args.min_wait, args.max_wait)
    return print_topic_list(node.snapshot(), args)


def topic_info(node: GraphTool, args) -> int:
    topic = node.resolve_topic_name(args.topic_name)
    types = node.wait_for_types(topic, timeout=max(TYPE_WAIT, args.max_wait))
    if types is None:
        print(f"Unknown topic '{topic}'", file=sys.stderr)
        return 1
    node.settle(args.settle, args.min_wait, args.max_wait)  # every endpoint, not the first
    types = node.wait_for_types(topic, timeout=0) or types
    end = '\n\n' if args.verbose else '\n'
    print(f'Type: {types[0] if len(types) == 1 else types}', end=end)
    for title, endpoints in (('Publisher', node.get_publishers_info_by_topic(topic)),
                             ('Subscription', node.get_subscriptions_info_by_topic(topic))):
        print(f'{title} count: {len(endpoints)}', end=end)
        if args.verbose:
            for info in sorted(endpoints, key=lambda i: (i.node_namespace, i.node_name)):
                print(format_endpoint(info), end=end)
    return 0


def topic_type(node: GraphTool, args) -> int:
    topic = node.resolve_topic_name(args.topic_name)
    types = node.wait_for_types(topic)
    if types is None or (is_hidden(topic) and not args.include_hidden_topics):
        return 1   # as ros2cli: nothing printed
    for name in types:
        print(name)
    return 0


def find_topics(node: GraphTool, args) -> int:
    node.settle(args.settle, args.min_wait, args.max_wait)
    found = [name for name, types in node.snapshot().topic_names_and_types(
             args.include_hidden_topics)
             if args.topic_type in types]
    return print_names(found, args.count_topics)


def subscription_qos(node: GraphTool, topic: str, args) -> QoSProfile:
    """The options' profile when a ``--qos-*`` override is given; else the preset of
    ``--qos-profile`` (this tool's deep rosbag2 request when none is given) with reliability
    and durability those every publisher offers, so latched topics arrive latched."""
    if qos_overridden(args):
        return qos_from_options(args)
    request = node.request_qos(topic)
    if args.qos_profile is None:
        return request
    profile = qos_from_options(args)
    profile.reliability, profile.durability = request.reliability, request.durability
    return profile


def echo(node: GraphTool, args) -> int:
    topic = node.resolve_topic_name(args.topic_name)
    msg_type = import_message_type(args.message_type or node.wait_for_type(topic))
    style = EchoStyle(truncate_length=None if args.full_length else args.truncate_length,
                      no_arr=args.no_arr, no_str=args.no_str, flow_style=args.flow_style,
                      csv=args.csv,
                      table=not (args.no_table or args.field or args.csv or args.no_arr
                                 or args.no_str or args.flow_style), column_names={})
    limit = 1 if args.once else args.max_count or 0
    count = 0
    if style.table:
        name_columns_after_spaces(node, topic, style.column_names)

    def on_message(msg):
        nonlocal count
        count += 1
        if args.raw:
            print(msg, end='\n---\n', flush=True)
            return
        try:
            selected = select_field(msg, args.field)
        except ValueError as exc:
            raise SystemExit(f'topic echo: {exc}') from None
        text = format_message(selected, style)
        # As ros2cli: a CSV line stands alone; YAML and a plain field value end with ---.
        csv_line = style.csv and hasattr(selected, 'get_fields_and_field_types')
        print(text if csv_line else text + '\n---', flush=True)

    node.create_subscription(msg_type, topic, on_message, subscription_qos(node, topic, args),
                             raw=args.raw)
    deadline = None if args.timeout is None else time.monotonic() + args.timeout
    while not (limit and count >= limit):
        if deadline is not None and time.monotonic() >= deadline:
            break
        rclpy.spin_once(node, timeout_sec=POLL)
    return 0


def name_columns_after_spaces(node: GraphTool, topic: str, column_names: dict) -> None:
    """Rows of a run's `state` and action topics print under its spaces' field names: from
    the description latched beside them, once it is in (until then, the wire's names)."""
    namespace, _, name = topic.rpartition('/')
    if name not in (contract.TOPIC_STATE, contract.TOPIC_ACTION,
                    contract.TOPIC_CONTINUOUS_ACTION):
        return

    def on_description(msg):
        try:
            column_names.update(codec.named_columns(codec.decode_description(msg)))
        except codec.ContractError:
            pass   # not a description we read: the wire's names stay
    node.create_subscription(String, contract.qualified(namespace, contract.TOPIC_DESCRIPTION),
                             on_description, contract.LATCHED_READER_QOS)


def measure(node: GraphTool, topic: str, stats, on_message) -> int:
    """Waits for the topic, subscribes (serialized: a message costs no decoding, and its
    size is what bw counts) and prints ``stats``' report every second until stopped."""
    types = node.wait_for_types(topic, timeout=math.inf)   # as ros2cli: until it appears
    node.create_subscription(import_message_type(types[0]), topic, on_message,
                             node.request_qos(topic), raw=True)
    next_report = time.monotonic() + REPORT_PERIOD
    while True:
        rclpy.spin_once(node, timeout_sec=POLL)
        if time.monotonic() >= next_report:
            next_report += REPORT_PERIOD
            report = stats.report()
            if report is not None:
                print(report, flush=True)


def hz(node: GraphTool, args) -> int:
    stats = HzStats(args.window_size)
    return measure(node, node.resolve_topic_name(args.topic_name), stats,
                   lambda data: stats.on_message(time.monotonic()))


def bw(node: GraphTool, args) -> int:
    topic = node.resolve_topic_name(args.topic)
    stats = BwStats(max(2, args.window))
    print(f'Subscribed to [{topic}]', flush=True)
    return measure(node, topic, stats,
                   lambda data: stats.on_message(time.monotonic(), len(data)))


def pub(node: GraphTool, args) -> int:
    try:
        msg_type = import_message_type(args.message_type)
    except (ImportError, AttributeError, ValueError):
        print(f'topic pub: the message type {args.message_type!r} is not installed',
              file=sys.stderr)
        return 1
    try:
        msg = fill_message(msg_type(), parse_values(
            sys.stdin.read() if args.stdin else args.values))
    except ValueError as exc:
        print(f'topic pub: {exc}', file=sys.stderr)
        return 1
    times = 1 if args.once else args.times
    wanted = args.wait_matching_subscriptions
    wanted = int(times != 0) if wanted is None else wanted
    publisher = node.create_publisher(msg_type, node.resolve_topic_name(args.topic_name),
                                      qos_from_options(args))
    start = time.monotonic()
    if publisher.get_subscription_count() < wanted:
        print(f'Waiting for at least {wanted} matching subscription(s)...', flush=True)
    while publisher.get_subscription_count() < wanted:
        if args.max_wait_time_secs is not None \
                and time.monotonic() - start >= args.max_wait_time_secs:
            print(f'topic pub: timed out waiting for subscriptions: expected {wanted}, '
                  f'matched {publisher.get_subscription_count()}', file=sys.stderr)
            return 1
        rclpy.spin_once(node, timeout_sec=POLL)
    print('publisher: beginning loop', flush=True)
    count = 0
    period = 1.0 / args.rate
    next_time = time.monotonic()
    while times == 0 or count < times:
        delay = next_time - time.monotonic()
        if delay > 0:
            rclpy.spin_once(node, timeout_sec=delay)
            continue
        next_time += period
        count += 1
        publisher.publish(msg)
        if args.print and count % args.print == 0:
            print(f'publishing #{count}: {msg!r}\n', flush=True)
    time.sleep(args.keep_alive)   # time for the last messages to reach the wire
    return 0


VERBS = {'list': list_topics, 'info': topic_info, 'type': topic_type, 'find': find_topics,
         'echo': echo, 'hz': hz, 'bw': bw, 'pub': pub}


def main(argv=None) -> int:
    args, ros_args = parse_args(sys.argv[1:] if argv is None else argv)
    return run_tool('topic', VERBS[args.verb], args, ros_args,
                    getattr(args, 'node_name', None) or 'topic_tool')


if __name__ == '__main__':
    raise SystemExit(main())
