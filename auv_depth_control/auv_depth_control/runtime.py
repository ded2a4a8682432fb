"""What every node shares at run time: ``run_node`` (init, build, spin, end cleanly on
SIGINT/SIGTERM), the executor, the control topics' QoS, stamp conversions and the splitting of
a tool's own arguments from ``--ros-args``.

Nodes spin on rclpy's EventsExecutor (rclpy.experimental, C++ event queue): in the
simulation-time lockstep it is about five times faster than the SingleThreadedExecutor with
all nodes in one process, and about 1.8 times with a process each.
``AUV_EXECUTOR=single`` selects the SingleThreadedExecutor instead.
"""

import os

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.time import Time

from auv_depth_control.exceptions import StartupError
from auv_depth_control.parameters.ros import exit_on_bad_parameters

__all__ = ['CONTROL_QOS', 'make_executor', 'ns_to_stamp', 'run_node', 'sec_to_stamp',
           'split_ros_args', 'stamp_to_ns', 'stamp_to_sec']

# Reliable, keep last 100: a reliable publisher matches reliable and best-effort subscribers,
# and a reliable reader (a recorder, a plot) that falls up to 100 samples behind loses none.
CONTROL_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                         history=HistoryPolicy.KEEP_LAST)


def stamp_to_sec(stamp):
    return stamp.sec + stamp.nanosec * 1e-9


def stamp_to_ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def sec_to_stamp(t):
    return Time(nanoseconds=int(round(t * 1e9))).to_msg()


def ns_to_stamp(ns):
    return Time(nanoseconds=ns).to_msg()


def make_executor(context=None):
    if os.environ.get('AUV_EXECUTOR', 'events') == 'single':
        return SingleThreadedExecutor(context=context)
    from rclpy.experimental import EventsExecutor
    return EventsExecutor(context=context)


def run_node(factory, name, args=None, done=None):
    """Build ``factory()`` and spin it until shutdown, or until ``done(node)`` is true."""
    rclpy.init(args=args)
    try:
        node = factory()
    except StartupError as e:
        rclpy.try_shutdown()
        exit_on_bad_parameters(name, e)
    executor = make_executor()
    executor.add_node(node)
    try:
        # spin_once in a loop, not spin(): EventsExecutor.spin() of rclpy 7.1.6 keeps a core
        # busy even when idle.
        while rclpy.ok() and not (done is not None and done(node)):
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        # A callback that was already running when a signal shut the context down may fail
        # on the dead context: that is the shutdown, not an error.
        if rclpy.ok():
            raise
    finally:
        executor.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown()


def split_ros_args(argv):
    """(the program's own arguments, argv[0] + the ROS arguments): ``--ros-args ... [--]``
    sections go to rclpy, everything else to argparse (so that an own ``OLD:=NEW`` is not
    taken for a legacy ROS remap rule)."""
    own, ros, in_ros = [], list(argv[:1]), False
    for a in argv[1:]:
        if a == '--ros-args':
            in_ros = True
            ros.append(a)
        elif in_ros and a == '--':
            in_ros = False
        elif in_ros:
            ros.append(a)
        else:
            own.append(a)
    return own, ros
