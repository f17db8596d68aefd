"""Raw rclpy ping-pong between two processes, with the contract's message sizes.

``pingpong.py echo``  answers every ping with a pong (an action-sized Int64MultiArray);
``pingpong.py ping``  sends pings one at a time and prints round trips per second as JSON.
A ping is one state-sized Float64MultiArray (``--pattern single``) or, as in the lock-step
protocol, a reward-sized and a state-sized one on two topics (``--pattern lockstep``).
No codec, no env, no agent: the floor under the lock-step protocol.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from std_msgs.msg import Float64MultiArray, Int64MultiArray

from rl_msgs_py import codec, contract


def make_executor(name: str):
    if name == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    return SingleThreadedExecutor()


class Echo(Node):
    def __init__(self, parts: int):
        super().__init__('pingpong_echo')
        self.parts, self.received = parts, 0
        self.pong = codec.encode_action(codec.make_action_batch([0], 0, 0, [1]))
        self.pub = self.create_publisher(Int64MultiArray, 'pong', contract.STREAM_QOS)
        self.create_subscription(Float64MultiArray, 'ping', self.on_ping, contract.STREAM_QOS)
        self.create_subscription(Float64MultiArray, 'ping_reward', self.on_ping,
                                 contract.STREAM_QOS)

    def on_ping(self, msg):
        self.received += 1
        if self.received % self.parts == 0:
            self.pub.publish(self.pong)


class Ping(Node):
    def __init__(self, seconds: float, parts: int):
        super().__init__('pingpong_ping')
        self.parts = parts
        self.ping = codec.encode_state(codec.make_state_batch([0], 0, 0, [[5.0]]))
        self.ping_reward = codec.encode_reward(
            codec.make_reward_batch([0], 0, 1, 0.0, False, False))
        self.pub = self.create_publisher(Float64MultiArray, 'ping', contract.STREAM_QOS)
        self.reward_pub = self.create_publisher(Float64MultiArray, 'ping_reward',
                                                contract.STREAM_QOS)
        self.create_subscription(Int64MultiArray, 'pong', self.on_pong, contract.STREAM_QOS)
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
    p.add_argument('--executor', choices=('single', 'events'), default='single')
    p.add_argument('--pattern', choices=('single', 'lockstep'), default='single')
    args = p.parse_args(argv)
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    executor = make_executor(args.executor)
    parts = 2 if args.pattern == 'lockstep' else 1
    try:
        if args.role == 'echo':
            executor.add_node(Echo(parts))
            executor.spin()
            return 0
        node = Ping(args.seconds, parts)
        executor.add_node(node)
        # Graph queries need no spinning; wait until both directions are matched.
        while node.pub.get_subscription_count() == 0 or node.count_publishers('pong') == 0:
            time.sleep(0.05)
        time.sleep(0.5)
        node.send()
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
