"""A minimal reproduction: rclpy's EventsExecutor.spin() delivers no subscription callback.

Two processes ping-pong std_msgs/Int64 (reliable, keep last DEPTH). The echo side spins its
node with the EventsExecutor, either with ``spin()`` or with a loop of ``spin_once(0.1)``; the
ping side sends one message, answers every pong, and counts round trips for 5 s.

    scripts/ros_env.sh python bench/events_executor_repro.py echo spin 10 &
    scripts/ros_env.sh python bench/events_executor_repro.py ping future 10

Measured here (rclpy 7.1.6 from the ros-jazzy-rclpy PyPI wheel, Fast DDS, 2-core machine): with
``spin_once`` on the echo side 2000 round trips take 0.5-1.9 s; with ``spin()`` there are 0
round trips in 5 s, whatever the depth (10, 100, 1000), while the process spins at ~10% of a
core and outlives a SIGTERM (only SIGKILL ends it). The ping side works with either
``spin_once`` or ``spin_until_future_complete``. So the stall in our benchmark came from
``EventsExecutor.spin()`` itself, not from our messages or QoS. Our nodes do not use it: their
hot path (rl_runtime/hot_path.py) waits on a small wait set of their own.

Upstream: the EventsExecutor is experimental and was backported to Jazzy in rclpy 7.1.4
(ros2/rclpy#1435, from #1389); later Jazzy releases fix parts of it (7.1.9: resuming async
tasks awaiting a future, #1560; 7.1.11: async subscription and service callbacks, #1613). We
found no upstream report of this exact stall; the PyPI wheel here is 7.1.6, so the next step
is to rerun this script against a newer wheel before reporting it.
"""
import sys
import time

import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.task import Future
from std_msgs.msg import Int64


def main() -> int:
    role, how = sys.argv[1], sys.argv[2]          # echo: spin | once; ping: once | future
    depth = int(sys.argv[3]) if len(sys.argv) > 3 else 10
    rclpy.init()
    node = Node('repro_' + role)
    executor = EventsExecutor()
    executor.add_node(node)
    if role == 'echo':
        pub = node.create_publisher(Int64, 'pong', depth)
        node.create_subscription(Int64, 'ping', pub.publish, depth)
        if how == 'spin':
            executor.spin()
        else:
            end = time.time() + 8
            while time.time() < end:
                executor.spin_once(timeout_sec=0.1)
        return 0
    pub = node.create_publisher(Int64, 'ping', depth)
    count, done = [0], Future()

    def on_pong(msg):
        count[0] += 1
        if count[0] >= 2000:
            done.set_result(True)
        else:
            pub.publish(Int64(data=count[0]))
    node.create_subscription(Int64, 'pong', on_pong, depth)
    while pub.get_subscription_count() == 0 or node.count_publishers('pong') == 0:
        time.sleep(0.05)
    time.sleep(0.5)
    start = time.time()
    pub.publish(Int64(data=0))
    if how == 'once':
        while not done.done() and time.time() - start < 5:
            executor.spin_once(timeout_sec=0.1)
    else:
        executor.spin_until_future_complete(done, timeout_sec=5)
    print(f'{how}: {count[0]} round trips in {time.time() - start:.2f} s', flush=True)
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
