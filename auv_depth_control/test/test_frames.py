"""ROS (ENU world, FLU body) to marine (depth down, pitch nose up) conversions: the signs.

Families:
- worked examples: a vehicle 10 m down, level, nose up, nose down, at any heading and roll,
  each with the depth, pitch and pitch rate a diver would read off, and a pressure of
  10 m of seawater.
- cross-checks: the quaternion rotation against rotation matrices built independently; the
  odometry path against the depth-plane model's own kinematics z_dot = -U theta.
- the depth-rate estimator: exact on a ramp, filtered, and it refuses stamps that do not
  advance.
"""

import math

import numpy as np
from numpy.testing import assert_allclose
import pytest

from auv_depth_control.exceptions import ConfigError
from auv_depth_control.frames import (
    body_x_elevation,
    depth_from_odometry,
    depth_from_pressure,
    DepthRateEstimator,
    from_odometry,
    from_pressure_imu,
    marine_pitch,
    marine_pitch_rate,
    rotate,
)


def quat(axis, angle):
    """(x, y, z, w) of a rotation by ``angle`` about ``axis``."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    s = math.sin(angle / 2.0)
    return (a[0] * s, a[1] * s, a[2] * s, math.cos(angle / 2.0))


def qmul(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz)


def enu_flu(yaw=0.0, pitch_flu=0.0, roll=0.0):
    """ROS attitude from ZYX Euler angles in the ROS sense (pitch_flu positive nose DOWN)."""
    return qmul(qmul(quat((0, 0, 1), yaw), quat((0, 1, 0), pitch_flu)), quat((1, 0, 0), roll))


def matrix(yaw, pitch, roll):
    cy, sy, cp, sp, cr, sr = (math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch),
                              math.cos(roll), math.sin(roll))
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz @ ry @ rx


LEVEL = (0.0, 0.0, 0.0, 1.0)


# -- worked examples -------------------------------------------------------------------------
def test_level_vehicle_ten_metres_down():
    """z = -10 m in ENU with the surface at z = 0 is 10 m depth; level means pitch 0."""
    s = from_odometry(-10.0, LEVEL, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert (s.depth, s.depth_rate, s.pitch, s.pitch_rate) == (10.0, 0.0, 0.0, 0.0)


def test_datum_is_the_surface_height_in_the_world_frame():
    """An odom frame whose origin is 2 m below the surface: z = -3 m is 5 m depth."""
    assert depth_from_odometry(-3.0, datum=2.0) == 5.0


def test_nose_up_is_a_negative_ros_pitch_and_a_positive_marine_pitch():
    """Nose 0.1 rad up: in REP 103 (FLU) that is pitch -0.1 (rotation about y-left turns the
    nose down), the body x axis points 0.1 rad above the horizon, and theta = +0.1."""
    q = enu_flu(pitch_flu=-0.1)
    fwd = rotate(q, (1.0, 0.0, 0.0))
    assert fwd[2] == pytest.approx(math.sin(0.1)) and fwd[2] > 0.0   # the nose is up
    assert marine_pitch(q) == pytest.approx(0.1, abs=1e-12)
    assert marine_pitch(enu_flu(pitch_flu=0.2)) == pytest.approx(-0.2, abs=1e-12)


@pytest.mark.parametrize('yaw', [0.0, math.pi / 2, -2.5, math.pi])
@pytest.mark.parametrize('roll', [0.0, 0.3, -1.2])
def test_pitch_does_not_depend_on_heading_or_roll(yaw, roll):
    """The elevation of the nose is the same at any heading and bank angle."""
    assert marine_pitch(enu_flu(yaw, -0.25, roll)) == pytest.approx(0.25, abs=1e-12)


def test_nose_up_rotation_is_a_negative_ros_rate_and_a_positive_marine_rate():
    """angular_velocity.y = +0.05 rad/s (FLU) turns the nose down: q = -0.05."""
    assert marine_pitch_rate(0.05) == -0.05
    s = from_pressure_imu(10.0, 0.0, LEVEL, (0.0, -0.05, 0.0))
    assert s.pitch_rate == 0.05


def test_ten_metres_of_seawater():
    """p = 101325 Pa + 1025 kg/m^3 * 9.80665 m/s^2 * 10 m is 10 m depth; p_atm is 0 m."""
    assert depth_from_pressure(101325.0 + 1025.0 * 9.80665 * 10.0) == pytest.approx(10.0)
    assert depth_from_pressure(101325.0) == 0.0
    assert depth_from_pressure(2e5, water_density=1000.0, gravity=10.0,
                               atmospheric_pressure=1e5) == pytest.approx(10.0)
    with pytest.raises(ConfigError, match='water_density'):
        depth_from_pressure(2e5, water_density=0.0)


# -- cross-checks ----------------------------------------------------------------------------
@pytest.mark.parametrize('angles', [(0.3, -0.2, 0.1), (2.0, 0.7, -0.4), (-1.0, 1.2, 2.5)])
def test_rotation_matches_the_euler_matrix(angles):
    """rotate(q, v) equals Rz(yaw) Ry(pitch) Rx(roll) v, and the elevation of the body x
    axis is minus the ROS pitch (asin(-R[2, 0]) is the ZYX pitch)."""
    yaw, pitch, roll = angles
    q = enu_flu(yaw, pitch, roll)
    r = matrix(yaw, pitch, roll)
    for v in np.eye(3):
        assert_allclose(rotate(q, v), r @ v, atol=1e-12)
    assert body_x_elevation(q) == pytest.approx(-pitch, abs=1e-12)


def test_odometry_agrees_with_the_model_kinematics():
    """Forward at U = 2 m/s with the nose up by theta = 0.1: the model says z_dot = -U theta
    (ascending, small angle); the conversion gives -U sin(theta), positive speed forward."""
    u, theta = 2.0, 0.1
    s = from_odometry(-10.0, enu_flu(yaw=0.7, pitch_flu=-theta), (u, 0.0, 0.0),
                      (0.0, 0.0, 0.0))
    assert s.pitch == pytest.approx(theta)
    assert s.depth_rate == pytest.approx(-u * math.sin(theta))
    assert s.depth_rate == pytest.approx(-u * theta, rel=2e-3)
    assert s.forward_speed == u


def test_heave_of_a_level_vehicle():
    """Level, body velocity z = -0.5 m/s (FLU: down): descending, depth_rate = +0.5."""
    s = from_odometry(-10.0, LEVEL, (0.0, 0.0, -0.5), (0.0, 0.0, 0.0))
    assert s.depth_rate == 0.5


def test_not_a_quaternion_is_refused():
    with pytest.raises(ValueError, match='quaternion'):
        marine_pitch((0.0, 0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match='quaternion'):
        marine_pitch((math.nan, 0.0, 0.0, 1.0))


# -- depth rate from pressure ----------------------------------------------------------------
def test_depth_rate_is_exact_on_a_ramp_without_filter():
    est = DepthRateEstimator(tau=0.0)
    rates = [est.update(0.1 * k, 5.0 + 0.3 * 0.1 * k) for k in range(5)]
    assert rates[0] == 0.0
    assert_allclose(rates[1:], 0.3, rtol=1e-12)


def test_filtered_depth_rate_converges_and_ignores_repeated_stamps():
    est = DepthRateEstimator(tau=0.2)
    for k in range(200):
        r = est.update(0.02 * k, -0.5 * 0.02 * k)
    assert r == pytest.approx(-0.5, rel=1e-6)
    assert est.update(0.02 * 199, 100.0) == r   # stamp did not advance: unchanged
    with pytest.raises(ConfigError, match='depth_rate_filter'):
        DepthRateEstimator(tau=-1.0)
