"""ROS 2 node replaying a bag (``ros2 run rl_bag player``), like ``ros2 bag play``.

The recorded bytes are published as they are (no decode), in log-time order, with the recorded
spacing divided by ``rate``, on publishers with the recorded QoS (rosbag2's rule: the offered
profile when all recorded publishers agreed; latched topics stay transient_local, so a late
subscriber still gets the last message). A publishing thread keeps the timing; the executor
serves ``~/pause``, ``~/resume``, ``~/toggle_paused``, ``~/play_next`` and ``~/is_paused``
(std_srvs/Trigger: rosbag2's own service types are not part of this workspace; is_paused's
message is JSON with the matched subscriber count of each publisher).
"""
from __future__ import annotations

import json
import threading
import time

import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from std_srvs.srv import Trigger

from rl_bag.bag_cli import Option, parameter_overrides, run_bag_node
from rl_bag.decode import import_message_type
from rl_bag.playback import PlaybackClock, in_log_time_order, parse_remaps
from rl_bag.player_config import PlayerConfig
from rl_bag.qos import adapt_offer_to_recorded_offers, parse_profiles
from rl_bag.reader import Bag, BagError
from rl_bag.ros_qos import to_rclpy
from rl_core.config import ConfigError
from rl_runtime.ros_params import declare_configs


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
    Option('remap', ('--remap',), metavar='FROM:=TO'),
    Option('start_paused', ('-p', '--start-paused')),
    Option('delay', ('-d', '--delay')),
    Option('linger', ('--linger',)),
)


def main(args=None) -> int:
    return run_bag_node(PlayerNode, 'player', PlayerConfig, OPTIONS, 'Replay a bag.', args)


if __name__ == '__main__':
    raise SystemExit(main())
