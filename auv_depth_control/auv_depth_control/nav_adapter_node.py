"""nav_adapter: builds the depth-plane ``state`` (auv_interfaces/DepthPlaneState) from a
vehicle's standard navigation outputs, converted to the marine convention (``frames``).

``source: odometry`` subscribes ``odom`` (nav_msgs/Odometry; REP 105: pose in an ENU world
frame, twist in the FLU body frame) and publishes one state per message: depth = depth_datum
- z, pitch and pitch rate FLU -> marine, depth rate from the body twist rotated into the world.
``source: pressure_imu`` subscribes ``pressure`` (sensor_msgs/FluidPressure, absolute, Pa) and
``imu`` (sensor_msgs/Imu; REP 145: orientation in ENU, angular velocity in FLU) and publishes
one state per pressure sample with the latest Imu sample (when it is within max_imu_age):
depth = (p - p_atm) / (rho g), depth rate = the differenced depth through a low-pass.

Each state is stamped with its source's header stamp (the pressure's in pressure_imu mode), so
the controller's freshness checks see the sensor time. Inputs use the sensor-data QoS (best
effort: matches reliable and best-effort publishers); ``state`` uses the control topics' QoS.
Remap the inputs to the vehicle's topics: ``-r odom:=/nav/odometry``.
"""

import math

from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import FluidPressure, Imu

from auv_depth_control import frames
from auv_depth_control.parameters.nav_adapter import adapter_from_params, NODE_PARAMS
from auv_depth_control.parameters.ros import ParameterSet
from auv_depth_control.runtime import CONTROL_QOS, run_node, stamp_to_sec
from auv_interfaces.msg import DepthPlaneState

__all__ = ['NavAdapterNode', 'main']


def _xyzw(q):
    return (q.x, q.y, q.z, q.w)


def _xyz(v):
    return (v.x, v.y, v.z)


class NavAdapterNode(Node):
    def __init__(self, **kwargs):
        super().__init__('nav_adapter', **kwargs)
        self.params = ParameterSet(self, NODE_PARAMS, adapter_from_params, self._apply)
        self.cfg = self.params.built
        self.rate = self.cfg.rate_estimator()
        self.imu = None          # the latest sensor_msgs/Imu
        self.published = 0
        self.dropped = 0
        self.pub = self.create_publisher(DepthPlaneState, 'state', CONTROL_QOS)
        if self.cfg.source == 'odometry':
            self.create_subscription(Odometry, 'odom', self._on_odometry,
                                     qos_profile_sensor_data)
            inputs = self.resolve_topic_name('odom')
        else:
            self.create_subscription(FluidPressure, 'pressure', self._on_pressure,
                                     qos_profile_sensor_data)
            self.create_subscription(Imu, 'imu', self._on_imu, qos_profile_sensor_data)
            inputs = f'{self.resolve_topic_name("pressure")} + {self.resolve_topic_name("imu")}'
        self.get_logger().info(f'{self.cfg.source}: {inputs} -> '
                               f'{self.resolve_topic_name("state")}')

    def _apply(self, cfg):
        if cfg.depth_rate_filter != self.cfg.depth_rate_filter:
            self.rate.tau = cfg.depth_rate_filter
        self.cfg = cfg

    def _frame(self, source_frame):
        return self.cfg.frame_id or source_frame

    def _drop(self, why):
        self.dropped += 1
        self.get_logger().warn(f'sample dropped: {why}', throttle_duration_sec=2.0)

    def _on_odometry(self, msg):
        p, t = msg.pose.pose, msg.twist.twist
        try:
            s = frames.from_odometry(p.position.z, _xyzw(p.orientation), _xyz(t.linear),
                                     _xyz(t.angular), self.cfg.depth_datum)
        except ValueError as e:
            self._drop(str(e))
            return
        self._publish(msg.header.stamp, self._frame(msg.child_frame_id), s)

    def _on_imu(self, msg):
        self.imu = msg

    def _on_pressure(self, msg):
        t = stamp_to_sec(msg.header.stamp)
        depth = self.cfg.pressure_depth(msg.fluid_pressure)
        if not math.isfinite(depth):
            self._drop(f'fluid_pressure {msg.fluid_pressure}')
            return
        rate = self.rate.update(t, depth)
        imu = self.imu
        if imu is None:
            self._drop('no Imu sample yet')
            return
        if imu.orientation_covariance[0] == -1.0:
            self._drop('the Imu gives no orientation (orientation_covariance[0] = -1)')
            return
        if abs(stamp_to_sec(imu.header.stamp) - t) > self.cfg.max_imu_age:
            self._drop(f'the latest Imu sample is {stamp_to_sec(imu.header.stamp) - t:+.3f} s '
                       f'from the pressure sample (max_imu_age {self.cfg.max_imu_age} s)')
            return
        try:
            s = frames.from_pressure_imu(depth, rate, _xyzw(imu.orientation),
                                         _xyz(imu.angular_velocity))
        except ValueError as e:
            self._drop(str(e))
            return
        self._publish(msg.header.stamp, self._frame(imu.header.frame_id), s)

    def _publish(self, stamp, frame_id, s):
        m = DepthPlaneState()
        m.header.stamp = stamp
        m.header.frame_id = frame_id
        m.depth, m.depth_rate = s.depth, s.depth_rate
        m.pitch, m.pitch_rate = s.pitch, s.pitch_rate
        self.pub.publish(m)
        self.published += 1


def main(args=None):
    run_node(NavAdapterNode, 'nav_adapter', args)


if __name__ == '__main__':
    main()
