"""An extra reader for test_recording.py: ``python extra_subscriber.py NAME`` subscribes the
autopilot's topics (reliable, like a plot or a second recorder) and counts what it gets."""

import signal
import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from auv_depth_control.runtime import CONTROL_QOS
from auv_interfaces.msg import ControllerState, DepthPlaneState, DepthSetpoint, SternPlaneCommand


def main():
    rclpy.init()
    node = Node(sys.argv[1])
    counts = {}
    for cls, topic in ((DepthPlaneState, 'state'), (DepthSetpoint, 'depth_setpoint'),
                       (SternPlaneCommand, 'delta_s_cmd'), (ControllerState, 'controller_state'),
                       (Clock, '/clock')):
        counts[topic] = 0

        def cb(_m, t=topic):
            counts[t] += 1
        node.create_subscription(cls, topic, cb, CONTROL_QOS)
    signal.signal(signal.SIGTERM, lambda *_: rclpy.try_shutdown())
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    print(counts, flush=True)


if __name__ == '__main__':
    main()
