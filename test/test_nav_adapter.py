"""nav_adapter over DDS: standard navigation messages in, DepthPlaneState out, signs right.

Families:
- odometry: a nav_msgs/Odometry of a vehicle 12 m down, nose 0.1 rad up, pitching up, going
  forward, becomes the state a diver would read (depth +12, pitch +0.1, pitch rate +0.02,
  ascending), stamped with the odometry's stamp and the configured frame id.
- pressure + imu: FluidPressure of 10 m of seawater and an Imu with the nose down give depth
  10, a negative pitch, the pressure's stamp and, with frame_id empty, the Imu's frame; an
  Imu sample too far from the pressure sample, or without orientation, publishes nothing.
- parameters: a bad density stops the node at start with the parameter's name; at run time
  it is refused and the old value stays in force.
"""

import math

from geometry_msgs.msg import Quaternion
from nav_msgs.msg import Odometry
import pytest
import rclpy
from rclpy.parameter import Parameter
from ros_helpers import wait_for
from sensor_msgs.msg import FluidPressure, Imu

from auv_depth_control.exceptions import StartupError
from auv_depth_control.nav_adapter_node import NavAdapterNode
from auv_interfaces.msg import DepthPlaneState


def q_pitch_flu(angle):
    """ENU/FLU attitude with ROS pitch ``angle`` (positive nose DOWN), level and heading east."""
    return Quaternion(x=0.0, y=math.sin(angle / 2), z=0.0, w=math.cos(angle / 2))


def stamp(sec, nanosec=0):
    return rclpy.time.Time(seconds=sec, nanoseconds=nanosec).to_msg()


@pytest.fixture
def rig(ros_context, executor):
    def make(*overrides):
        node = NavAdapterNode(context=ros_context,
                              cli_args=['--ros-args'] + [a for o in overrides for a in ('-p', o)])
        src = rclpy.create_node('nav_source', context=ros_context)
        got = []
        src.create_subscription(DepthPlaneState, 'state', got.append, 10)
        executor.add_node(node)
        executor.add_node(src)
        return node, src, got
    return make


def _connected(pub, n=1):
    return lambda: pub.get_subscription_count() >= n


def test_odometry_becomes_the_marine_state(rig, executor):
    node, src, got = rig()
    pub = src.create_publisher(Odometry, 'odom', 10)
    assert wait_for(_connected(pub), 10.0, executor)
    m = Odometry()
    m.header.stamp, m.header.frame_id, m.child_frame_id = stamp(41, 5), 'odom', 'base_link'
    m.pose.pose.position.z = -12.0
    m.pose.pose.orientation = q_pitch_flu(-0.1)       # ROS pitch -0.1 = nose 0.1 rad UP
    m.twist.twist.linear.x = 1.5                     # forward, body frame
    m.twist.twist.angular.y = -0.02                  # FLU y rate < 0 = nose going UP
    pub.publish(m)
    assert wait_for(lambda: got, 10.0, executor)
    s = got[0]
    assert (s.header.stamp.sec, s.header.stamp.nanosec) == (41, 5)
    assert s.header.frame_id == 'base_link_frd'
    assert s.depth == pytest.approx(12.0)
    assert s.pitch == pytest.approx(0.1)
    assert s.pitch_rate == pytest.approx(0.02)
    assert s.depth_rate == pytest.approx(-1.5 * math.sin(0.1))   # nose up, forward: ascends


def test_pressure_and_imu_become_the_marine_state(rig, executor):
    node, src, got = rig('source:=pressure_imu', "frame_id:=''", 'depth_rate_filter:=0.0')
    imu_pub = src.create_publisher(Imu, 'imu', 10)
    p_pub = src.create_publisher(FluidPressure, 'pressure', 10)
    assert wait_for(lambda: _connected(imu_pub)() and _connected(p_pub)(), 10.0, executor)
    imu = Imu()
    imu.header.stamp, imu.header.frame_id = stamp(7), 'imu_link'
    imu.orientation = q_pitch_flu(0.2)               # ROS pitch +0.2 = nose DOWN
    imu.angular_velocity.y = 0.03                    # nose going down
    imu_pub.publish(imu)
    assert wait_for(lambda: node.imu is not None, 10.0, executor)
    for k, depth in enumerate((10.0, 10.1)):
        p = FluidPressure()
        p.header.stamp = stamp(7, k * 100_000_000)
        p.fluid_pressure = 101325.0 + 1025.0 * 9.80665 * depth
        p_pub.publish(p)
        assert wait_for(lambda: len(got) > k, 10.0, executor)
    first, second = got
    assert (second.header.stamp.sec, second.header.stamp.nanosec) == (7, 100_000_000)
    assert first.header.frame_id == 'imu_link'
    assert first.depth == pytest.approx(10.0) and second.depth == pytest.approx(10.1)
    assert first.depth_rate == 0.0 and second.depth_rate == pytest.approx(1.0)
    assert first.pitch == pytest.approx(-0.2) and first.pitch_rate == pytest.approx(-0.03)


def test_stale_or_orientationless_imu_publishes_nothing(rig, executor):
    node, src, got = rig('source:=pressure_imu', 'max_imu_age:=0.05')
    imu_pub = src.create_publisher(Imu, 'imu', 10)
    p_pub = src.create_publisher(FluidPressure, 'pressure', 10)
    assert wait_for(lambda: _connected(imu_pub)() and _connected(p_pub)(), 10.0, executor)
    for imu_stamp, cov0 in ((stamp(5), 0.0), (stamp(6), -1.0)):
        imu = Imu()
        imu.header.stamp, imu.orientation = imu_stamp, q_pitch_flu(0.0)
        imu.orientation_covariance[0] = cov0
        imu_pub.publish(imu)
        assert wait_for(lambda: node.imu is not None and node.imu.header.stamp == imu_stamp,
                        10.0, executor)
        before = node.dropped
        p = FluidPressure(fluid_pressure=2e5)
        p.header.stamp = stamp(6)            # 1 s after the first Imu; same as the second
        p_pub.publish(p)
        assert wait_for(lambda: node.dropped > before, 10.0, executor)
    assert not got and node.published == 0


def test_bad_density_stops_the_start_and_is_refused_at_run_time(ros_context):
    with pytest.raises(StartupError, match='water_density'):
        NavAdapterNode(context=ros_context, cli_args=['--ros-args', '-p', 'water_density:=0.0'])
    node = NavAdapterNode(context=ros_context)
    try:
        r = node.set_parameters([Parameter('water_density', value=-3.0)])[0]
        assert not r.successful
        assert node.cfg.pressure_depth.rho == 1025.0
        r = node.set_parameters([Parameter('water_density', value=1000.0)])[0]
        assert r.successful and node.cfg.pressure_depth.rho == 1000.0
    finally:
        node.destroy_node()


def test_adapter_deploys_without_the_simulator():
    """The adapter runs on the vehicle: it imports nothing from auv_plant_sim."""
    import subprocess
    import sys
    program = (
        'import importlib.abc, sys\n'
        'class Block(importlib.abc.MetaPathFinder):\n'
        '    def find_spec(self, name, path=None, target=None):\n'
        "        if name.split('.')[0] == 'auv_plant_sim':\n"
        "            raise ImportError('blocked: ' + name)\n"
        'sys.meta_path.insert(0, Block())\n'
        'import auv_depth_control.nav_adapter_node\n'
        "assert not [m for m in sys.modules if m.split('.')[0] == 'auv_plant_sim']\n")
    r = subprocess.run([sys.executable, '-c', program], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0, r.stderr[-2000:]
