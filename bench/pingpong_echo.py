"""Echo side of the raw rclpy ping-pong: republishes every std_msgs/Float64 on /ping to /pong."""

import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from std_msgs.msg import Float64

from wire_graph.contract import LOCKSTEP_QOS


def main():
    rclpy.init()
    node = rclpy.create_node("bench_echo")
    pong = node.create_publisher(Float64, "pong", LOCKSTEP_QOS)
    node.create_subscription(Float64, "ping", pong.publish, LOCKSTEP_QOS)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException, RCLError):   # Ctrl-C, or shut down mid-wait
        pass
    finally:
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
