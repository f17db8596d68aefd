"""A node that keeps adding topics: ``graph_grower.py READY_FILE COUNT GAP``.

Creates a publisher on ``grow/topic_0``, writes READY_FILE, then adds ``grow/topic_1`` ...
``grow/topic_{COUNT-1}`` one every GAP seconds, and spins until stopped: a graph that is still
changing when a tool starts looking at it."""
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from std_msgs.msg import String


def main() -> int:
    ready_file, count, gap = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
    rclpy.init()
    node = rclpy.create_node('graph_grower')
    publishers = [node.create_publisher(String, 'grow/topic_0', 10)]
    with open(ready_file, 'w') as f:
        f.write('ready\n')
    try:
        for k in range(1, count):
            time.sleep(gap)
            publishers.append(node.create_publisher(String, f'grow/topic_{k}', 10))
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
