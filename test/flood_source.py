"""A hostile state source for test_reliability.py: ``python flood_source.py RATE SECONDS``
publishes DepthPlaneState samples at about RATE Hz for SECONDS, all with ONE stamp (a duplicate
flood), after waiting for a subscriber. Prints 'start', then the number sent."""

import sys
import time

import rclpy
from rclpy.node import Node

from auv_depth_control.runtime import CONTROL_QOS
from auv_interfaces.msg import DepthPlaneState


def main():
    rate, seconds = float(sys.argv[1]), float(sys.argv[2])
    rclpy.init()
    node = Node('flood_source')
    pub = node.create_publisher(DepthPlaneState, 'state', CONTROL_QOS)
    deadline = time.monotonic() + 20.0
    while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(float(sys.argv[3]) if len(sys.argv) > 3 else 1.0)
    m = DepthPlaneState()
    m.header.stamp = node.get_clock().now().to_msg()
    m.depth = 5.0
    print('start', flush=True)
    sent, t0 = 0, time.monotonic()
    period = 1.0 / rate
    while time.monotonic() - t0 < seconds:
        pub.publish(m)
        sent += 1
        lag = t0 + sent * period - time.monotonic()
        if lag > 0.0:
            time.sleep(lag)
    print(sent, flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()
