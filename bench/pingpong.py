"""Raw rclpy ping-pong between two processes, with the contract's message sizes.

``pingpong.py echo``  answers every ping with a pong (an action-sized Int64MultiArray);
``pingpong.py ping``  sends pings one at a time and prints round trips per second as JSON.
A ping is one state-sized Float64MultiArray (``--pattern single``) or, as in the lock-step
protocol, a reward-sized and a state-sized one on two topics (``--pattern lockstep``);
``--rows N`` gives every message N rows.

``--mode executor``: message objects through rclpy's SingleThreadedExecutor (what a plain
rclpy node does); ``--mode events``: the same with rclpy's EventsExecutor; ``--mode raw``:
serialized bytes taken by the nodes' own hot path (rl_runtime.hot_path), the floor under the
env and agent nodes. No codec work, no env, no agent.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from std_msgs.msg import Float64MultiArray, Int64MultiArray

from rl_msgs_py import codec, contract
from rl_runtime import hot_path


def make_executor(mode: str):
    if mode == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    return SingleThreadedExecutor()


def messages(rows: int, raw: bool):
    i = np.arange(rows)
    state = codec.make_state_batch(i, 0, 1, np.full((rows, 1), 5.0), 1, 1)
    reward = codec.make_reward_batch(i, 0, 1, 0.0, False, False, 1, 1)
    action = codec.make_action_batch(i, 0, 1, 1, 1, 1, 1)
    if raw:
        return (codec.encode_state_raw(state), codec.encode_reward_raw(reward),
                codec.encode_action_raw(action))
    return codec.encode_state(state), codec.encode_reward(reward), codec.encode_action(action)


def subscribe(node, msg_type, topic, callback, raw: bool):
    if raw:
        return hot_path.create_hot_subscription(node, msg_type, topic, callback,
                                                contract.STREAM_QOS)
    return node.create_subscription(msg_type, topic, callback, contract.STREAM_QOS)


class Echo(Node):
    def __init__(self, parts: int, rows: int, raw: bool):
        super().__init__('pingpong_echo')
        self.parts, self.received = parts, 0
        self.pong = messages(rows, raw)[2]
        self.pub = self.create_publisher(Int64MultiArray, 'pong', contract.STREAM_QOS)
        subscribe(self, Float64MultiArray, 'ping', self.on_ping, raw)
        subscribe(self, Float64MultiArray, 'ping_reward', self.on_ping, raw)

    def on_ping(self, msg):
        self.received += 1
        if self.received % self.parts == 0:
            self.pub.publish(self.pong)


class Ping(Node):
    def __init__(self, seconds: float, parts: int, rows: int, raw: bool):
        super().__init__('pingpong_ping')
        self.parts, self.raw = parts, raw
        self.ping, self.ping_reward, _ = messages(rows, raw)
        self.pub = self.create_publisher(Float64MultiArray, 'ping', contract.STREAM_QOS)
        self.reward_pub = self.create_publisher(Float64MultiArray, 'ping_reward',
                                                contract.STREAM_QOS)
        subscribe(self, Int64MultiArray, 'pong', self.on_pong, raw)
        self.seconds = seconds
        self.count = 0
        self.start = None
        self.done = Future()

    def on_pong(self, msg):
        if self.start is None:
            self.start = time.perf_counter()
        else:
            self.count += 1
        elapsed = time.perf_counter() - self.start
        if elapsed >= self.seconds:
            if not self.done.done():
                self.done.set_result(self.count / elapsed)
            if self.raw:
                raise KeyboardInterrupt   # leaves the hot-path spin
        else:
            self.send()

    def send(self):
        if self.parts == 2:
            self.reward_pub.publish(self.ping_reward)
        self.pub.publish(self.ping)


def main(argv=None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument('role', choices=('echo', 'ping'))
    p.add_argument('--seconds', type=float, default=5.0)
    p.add_argument('--mode', choices=('executor', 'events', 'raw'), default='executor')
    p.add_argument('--pattern', choices=('single', 'lockstep'), default='single')
    p.add_argument('--rows', type=int, default=1)
    args = p.parse_args(argv)
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    raw = args.mode == 'raw'
    executor = make_executor(args.mode)
    parts = 2 if args.pattern == 'lockstep' else 1
    try:
        if args.role == 'echo':
            node = Echo(parts, args.rows, raw)
            executor.add_node(node)
            if raw:
                hot_path.spin(node, executor)
            elif args.mode == 'events':
                # EventsExecutor.spin() delivers nothing here (bench/events_executor_repro.py);
                # a loop of spin_once does.
                while rclpy.ok():
                    executor.spin_once(timeout_sec=0.1)
            else:
                executor.spin()
            return 0
        node = Ping(args.seconds, parts, args.rows, raw)
        executor.add_node(node)
        # Graph queries need no spinning; wait until both directions are matched.
        while node.pub.get_subscription_count() == 0 or node.count_publishers('pong') == 0:
            time.sleep(0.05)
        time.sleep(0.5)
        node.send()
        if raw:
            try:
                hot_path.spin(node, executor)
            except KeyboardInterrupt:
                pass
        else:
            executor.spin_until_future_complete(node.done, timeout_sec=args.seconds + 30)
        if not node.done.done():
            print(json.dumps({'error': 'no answer'}))
            return 1
        print(json.dumps({'round_trips_per_s': node.done.result()}))
        return 0
    except KeyboardInterrupt:
        return 0
    finally:
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
