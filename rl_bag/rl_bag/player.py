"""Replaying a bag (``ros2 bag play``): the replay's timing, the player's parameters, the node.

The timing, without ROS: which message is due when, with rate, pause and step.

:class:`PlaybackClock` maps bag time (recorded log time, ns) onto wall time (s): message ``t``
is due at ``anchor_wall + (t - anchor_bag) / rate``. Pausing freezes bag time; resuming shifts
the anchor by the time spent paused; stepping (play-next) re-anchors at the message stepped to,
so the messages after it keep their original spacing. :func:`in_log_time_order` restores
log-time order over a stream that is only nearly sorted (files are written in batches).
"""
from __future__ import annotations

import heapq
import itertools
import json
import threading
import time
from dataclasses import dataclass
from typing import Iterable, Iterator

import rclpy
from builtin_interfaces.msg import Time
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from rl_bag.reader import Bag, BagError
from rl_bag.recorder import qos_overrides
from rl_core.config import ConfigError, ValidatedConfig, param
from rl_runtime.command_line import Option, parameter_overrides
from rl_runtime.qos_profiles import adapt_offer_to_recorded_offers, parse_profiles, to_rclpy
from rl_runtime.ros_params import declare_configs
from rl_runtime.serialized import import_message_type


class PlaybackClock:

    def __init__(self, rate: float = 1.0):
        if not rate > 0.0:
            raise ValueError('rate must be positive')
        self.rate = rate
        self.anchor_bag: int | None = None
        self.anchor_wall = 0.0
        self.paused_at: float | None = None

    @property
    def paused(self) -> bool:
        return self.paused_at is not None

    def start(self, bag_time: int, wall: float) -> None:
        self.anchor_bag, self.anchor_wall = bag_time, wall

    def due(self, bag_time: int) -> float:
        """Wall time at which a message with this log time is due (inf while paused)."""
        if self.paused_at is not None:
            return float('inf')
        return self.anchor_wall + (bag_time - self.anchor_bag) / 1e9 / self.rate

    def pause(self, wall: float) -> bool:
        if self.paused_at is not None:
            return False
        self.paused_at = wall
        return True

    def resume(self, wall: float) -> bool:
        if self.paused_at is None:
            return False
        self.anchor_wall += wall - self.paused_at
        self.paused_at = None
        return True

    def step_to(self, bag_time: int) -> None:
        """Play-next while paused: the bag's clock stands at this message now."""
        self.anchor_bag = bag_time
        self.anchor_wall = self.paused_at if self.paused_at is not None else self.anchor_wall

    def position(self, wall: float) -> int | None:
        """The bag time (ns) the replay stands at, at wall time ``wall``: where a paused replay
        stopped, where the last step went; None before the first message."""
        if self.anchor_bag is None:
            return None
        # Paused before the first message was due: the replay stands at its start.
        at = wall if self.paused_at is None else max(self.paused_at, self.anchor_wall)
        return self.anchor_bag + round((at - self.anchor_wall) * 1e9 * self.rate)

    def set_rate(self, rate: float, wall: float) -> None:
        if not rate > 0.0:
            raise ValueError('rate must be positive')
        if self.anchor_bag is not None and self.paused_at is None:
            # Keep the current bag position where it is.
            position = self.anchor_bag + (wall - self.anchor_wall) * 1e9 * self.rate
            self.anchor_bag, self.anchor_wall = int(position), wall
        self.rate = rate


def in_log_time_order(messages: Iterable, window_ns: int = 2_000_000_000) -> Iterator:
    """Yields ``messages`` (objects with ``log_time``) sorted by log time, assuming none comes
    more than ``window_ns`` after a later one; ties keep their file order."""
    heap: list = []
    counter = itertools.count()
    newest = None
    for message in messages:
        heapq.heappush(heap, (message.log_time, next(counter), message))
        newest = message.log_time if newest is None else max(newest, message.log_time)
        while heap and heap[0][0] < newest - window_ns:
            yield heapq.heappop(heap)[2]
    while heap:
        yield heapq.heappop(heap)[2]


def parse_remaps(remaps: Iterable[str]) -> dict[str, str]:
    """``['/a:=/b']`` -> ``{'/a': '/b'}``; raises ValueError on anything else."""
    out = {}
    for rule in remaps:
        source, sep, target = rule.partition(':=')
        if not sep or not source or not target:
            raise ValueError(f'remap {rule!r} is not FROM:=TO')
        out[source] = target
    return out


# ------------------------------------------------------------------------------------------------
# The player's parameters, declared in one block (``ros2 bag play``).

@dataclass(frozen=True)
class PlayerConfig(ValidatedConfig):
    bag: str = param('', 'Bag directory (or one .mcap file) to play.')
    rate: float = param(1.0, 'Playback speed factor (2.0 plays twice as fast).',
                        low=0.0, high=1000.0, low_open=True)
    loop: bool = param(False, 'Start again from the beginning at the end.')
    start_offset: float = param(0.0, 'Seconds of the bag to skip at the start.', low=0.0,
                                high=10.0**9)
    topics: tuple[str, ...] = param((), 'Only play these topics (empty: all).')
    remap: tuple[str, ...] = param((), 'Rename topics on playback, each FROM:=TO.')
    start_paused: bool = param(False, 'Wait for ~/resume (or step with ~/play_next).')
    delay: float = param(0.0, 'Seconds to wait after creating the publishers before playing '
                              '(lets subscribers match first).', low=0.0, high=3600.0)
    depth: int = param(1000, 'History depth of the publishers of volatile topics (latched '
                             'topics keep 1, the last message, as latching does).',
                       low=1, high=1_000_000)
    clock: float = param(0.0, 'Publish the replay\'s bag time on /clock (rosgraph_msgs/Clock) '
                              'this many times a second, for nodes and viewers with '
                              'use_sim_time (0: no /clock).', low=0.0, high=1000.0)
    linger: float = param(0.0, 'Seconds to stay up after the last message (latched topics '
                               'keep serving late subscribers meanwhile).', low=0.0,
                          high=10.0**6)
    qos_profile_overrides_path: str = param(
        '', 'YAML file of QoS profiles by the bag\'s topic names (history, depth, reliability, '
            'durability, ...) to publish those topics with, in place of the recorded offers, as '
            'ros2 bag play --qos-profile-overrides-path; empty: none.')

    def validate(self) -> None:
        if not self.bag:
            raise ConfigError('bag', 'no bag given')
        try:
            parse_remaps(self.remap)
        except ValueError as exc:
            raise ConfigError('remap', str(exc)) from None


# ------------------------------------------------------------------------------------------------
# The ROS 2 node replaying a bag, like ``ros2 bag play``.
#
# The recorded bytes are published as they are (no decode), in log-time order, with the recorded
# spacing divided by ``rate``, on publishers with the recorded QoS (rosbag2's rule: the offered
# profile when all recorded publishers agreed; latched topics stay transient_local, so a late
# subscriber still gets the last message). A publishing thread keeps the timing; the executor
# serves ``~/pause``, ``~/resume``, ``~/toggle_paused``, ``~/play_next`` and ``~/is_paused``
# (std_srvs/Trigger: rosbag2's own service types are not part of this workspace; is_paused's
# message is JSON with the matched subscriber count of each publisher).

# The /clock rate of --clock given alone (ros2 bag play's default).
CLOCK_HZ = 40.0
# Seconds between wake-ups of the main thread, so that a stop signal is acted on.
STOP_CHECK_PERIOD = 0.1
# How long a stopping player waits for its publishing thread to end.
JOIN_TIMEOUT = 5.0


class PlayerNode(Node):

    def __init__(self, overrides: dict | None = None):
        super().__init__('player', parameter_overrides=parameter_overrides(overrides or {}))
        self.config, = declare_configs(self, lambda values: [PlayerConfig])
        cfg = self.config
        try:
            self.bag = Bag(cfg.bag)
            self.channels = self.scan_channels()
        except BagError as exc:
            raise ConfigError('bag', str(exc)) from None
        remaps = parse_remaps(cfg.remap)
        overrides = qos_overrides(cfg.qos_profile_overrides_path, cfg.depth)
        wanted = set(cfg.topics) or set(self.channels)
        self.publishers_by_topic = {}
        for topic, channel in sorted(self.channels.items()):
            if topic not in wanted or channel.schema is None:
                continue
            try:
                msg_type = import_message_type(channel.schema.name)
            except (ImportError, AttributeError, ValueError):
                self.get_logger().warn(f'skipping {topic}: type {channel.schema.name} is not '
                                       'installed')
                continue
            offers = parse_profiles(channel.metadata.get('offered_qos_profiles', ''))
            qos = adapt_offer_to_recorded_offers(offers, depth=cfg.depth)
            if qos.latched:
                qos = adapt_offer_to_recorded_offers(offers, depth=1)
            qos = overrides.get(topic, qos)
            self.publishers_by_topic[topic] = self.create_publisher(
                msg_type, remaps.get(topic, topic), to_rclpy(qos))
        self.clock = PlaybackClock(cfg.rate)
        self.condition = threading.Condition()
        self.step_requests = 0
        self.stopping = False
        self.played = 0
        if cfg.start_paused:
            self.clock.pause(time.monotonic())
        for name, handler in (('pause', self.on_pause), ('resume', self.on_resume),
                              ('toggle_paused', self.on_toggle), ('play_next', self.on_next),
                              ('is_paused', self.on_is_paused)):
            self.create_service(Trigger, '~/' + name, handler)
        # run_node turns SIGINT/SIGTERM/SIGHUP into KeyboardInterrupt, which Python raises in the
        # main thread only when it runs Python code; an executor with nothing to do waits in the
        # middleware, deaf to signals. This timer wakes it often enough to stop at once.
        self.create_timer(STOP_CHECK_PERIOD, lambda: None)
        if cfg.clock > 0.0:
            # rosbag2's clock QoS: the newest time only, best effort.
            self.clock_pub = self.create_publisher(
                Clock, '/clock', QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
            self.create_timer(1.0 / cfg.clock, self.publish_clock)
        self.thread = threading.Thread(target=self.play, name='playback', daemon=True)
        self.thread.start()
        self.get_logger().info(
            f'playing {cfg.bag}: {len(self.publishers_by_topic)} topics at rate {cfg.rate:g}'
            + (' (paused)' if cfg.start_paused else ''))

    def scan_channels(self) -> dict:
        """Topics, types and QoS of the bag (one pass; a cut-off bag plays what it holds)."""
        for _ in self.bag.messages(topics=()):
            pass
        return dict(self.bag.channels)

    def publish_clock(self) -> None:
        with self.condition:
            position = self.clock.position(time.monotonic())
        if position is not None:
            seconds, nanoseconds = divmod(position, 10**9)
            self.clock_pub.publish(Clock(clock=Time(sec=seconds, nanosec=nanoseconds)))

    # --- services -------------------------------------------------------------------------

    def _answer(self, response, success: bool, message: str):
        response.success, response.message = success, message
        return response

    def on_pause(self, request, response):
        with self.condition:
            changed = self.clock.pause(time.monotonic())
            self.condition.notify_all()
        return self._answer(response, changed, 'paused' if changed else 'already paused')

    def on_resume(self, request, response):
        with self.condition:
            changed = self.clock.resume(time.monotonic())
            self.condition.notify_all()
        return self._answer(response, changed, 'resumed' if changed else 'not paused')

    def on_toggle(self, request, response):
        with self.condition:
            now = time.monotonic()
            paused = self.clock.pause(now) or not self.clock.resume(now)
            self.condition.notify_all()
        return self._answer(response, True, 'paused' if paused else 'resumed')

    def on_next(self, request, response):
        with self.condition:
            if not self.clock.paused:
                return self._answer(response, False, 'play_next works only while paused')
            self.step_requests += 1
            self.condition.notify_all()
        return self._answer(response, True, 'stepping to the next message')

    def on_is_paused(self, request, response):
        """success = paused; the message (JSON) also tells how many subscriptions each
        publisher has matched, so a caller can wait until its subscribers are really
        connected before resuming (discovery is asymmetric: a subscriber may see the player
        before the player sees it)."""
        matched = {t: p.get_subscription_count() for t, p in self.publishers_by_topic.items()}
        return self._answer(response, self.clock.paused, json.dumps(
            {'paused': self.clock.paused, 'played': self.played, 'matched': matched}))

    # --- the publishing thread ---------------------------------------------------------------

    def wait_until_due(self, log_time: int) -> bool:
        """Blocks until the message is due (or stepped to); False when stopping."""
        with self.condition:
            while not self.stopping:
                if self.clock.paused and self.step_requests:
                    self.step_requests -= 1
                    self.clock.step_to(log_time)
                    return True
                delay = self.clock.due(log_time) - time.monotonic()
                if delay <= 0:
                    return True
                self.condition.wait(timeout=None if delay == float('inf') else delay)
        return False

    def sleep(self, seconds: float) -> bool:
        """Waits, but not past a stop; False when stopping."""
        with self.condition:
            return not self.condition.wait_for(lambda: self.stopping, timeout=seconds)

    def play(self) -> None:
        """The publishing thread. It ends when the main thread unwinds (close()) whatever it
        is doing: every wait in here is on the condition close() notifies."""
        cfg = self.config
        try:
            if not self.sleep(cfg.delay):
                return
            while not self.stopping:
                self.play_once()
                if not cfg.loop:
                    break
            if not self.stopping:
                for publisher in self.publishers_by_topic.values():
                    publisher.wait_for_all_acked(Duration(seconds=5))
                self.sleep(cfg.linger)
        except BagError as exc:
            self.get_logger().error(str(exc))
        except Exception as exc:  # noqa: BLE001 - the context went away under us
            if not self.stopping:
                self.get_logger().error(f'playback stopped: {exc}')
        finally:
            if not self.stopping:
                self.get_logger().info(f'played {self.played} messages')
                rclpy.try_shutdown(context=self.context)

    def play_once(self) -> None:
        start = None
        topics = list(self.publishers_by_topic)
        for message in in_log_time_order(self.bag.messages(topics)):
            if start is None:
                # Integer nanoseconds: a float sum would round log times by up to 128 ns.
                start = message.log_time + round(self.config.start_offset * 1e9)
                with self.condition:
                    self.clock.start(start, time.monotonic())
            if message.log_time < start:
                continue
            if not self.wait_until_due(message.log_time):
                return
            self.publishers_by_topic[message.topic].publish(message.data)
            self.played += 1
        note = self.bag.recovery_note()
        if note:
            self.get_logger().warn(f'bag was not closed properly; {note}', once=True)

    def close(self) -> None:
        """Called by run_node as the main thread unwinds: stops the publishing thread."""
        interrupted = self.thread.is_alive()
        with self.condition:
            self.stopping = True
            self.condition.notify_all()
        self.thread.join(timeout=JOIN_TIMEOUT)
        if interrupted:
            self.get_logger().info(f'stopped after {self.played} messages')


# ros2 bag play's options, each onto its parameter.
OPTIONS = (
    Option('bag', metavar='BAG'),
    Option('rate', ('-r', '--rate')),
    Option('loop', ('-l', '--loop')),
    Option('start_offset', ('--start-offset',)),
    Option('topics', ('--topics',)),
    Option('remap', ('-m', '--remap'), metavar='FROM:=TO'),
    Option('clock', ('--clock',), metavar='HZ', const=CLOCK_HZ),
    Option('start_paused', ('-p', '--start-paused')),
    Option('delay', ('-d', '--delay')),
    Option('linger', ('--linger',)),
    Option('qos_profile_overrides_path', ('--qos-profile-overrides-path',), metavar='FILE'),
)
