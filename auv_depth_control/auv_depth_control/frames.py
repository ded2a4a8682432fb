"""From the ROS frame conventions to the depth plane's marine convention (pure, no ROS).

ROS (REP 103, REP 105): world ENU (x east, y north, z up), body FLU (x forward, y left, z up).
A positive rotation about the body y axis (left) turns the nose DOWN, so a ROS pitch is
positive nose down, and a positive angular velocity y is a nose-down rotation.

The depth plane (``DepthPlaneState``, the model, the controller) uses the marine convention
(SNAME; world NED, body FRD: x forward, y right, z down): depth positive down, pitch theta
positive nose UP, pitch rate q positive for a nose-up rotation. Between the two:

    depth      = datum - z_ENU              (datum: z of the water surface in the ENU frame)
    theta      = -pitch_FLU  = asin(up component of the body x axis)
    q          = -omega_y_FLU               (FRD y = -FLU y)
    depth_rate = -(vertical world velocity) = -(R v_body)_z
    depth      = (p - p_atm) / (rho g)      (from an absolute pressure, hydrostatic)

Pitch is taken from the quaternion as the elevation of the body x axis, so it does not depend
on yaw or on an Euler decomposition; near +-90 deg it saturates at +-pi/2. The depth-plane model
treats q as theta_dot, which holds for small roll.
"""

from dataclasses import dataclass
import math

from auv_depth_control.exceptions import ConfigError

__all__ = ['DepthPlaneSample', 'DepthRateEstimator', 'PressureDepth', 'body_x_elevation',
           'depth_from_odometry', 'depth_from_pressure', 'from_odometry', 'from_pressure_imu',
           'marine_pitch', 'marine_pitch_rate', 'rotate', 'SEAWATER_DENSITY',
           'STANDARD_ATMOSPHERE', 'STANDARD_GRAVITY', 'vertical_velocity']

STANDARD_GRAVITY = 9.80665          # m/s^2
STANDARD_ATMOSPHERE = 101325.0      # Pa
SEAWATER_DENSITY = 1025.0           # kg/m^3


@dataclass(frozen=True)
class DepthPlaneSample:
    """The fields of one DepthPlaneState, in the marine convention, plus the forward speed."""

    depth: float           # m, positive down
    depth_rate: float      # m/s, positive descending
    pitch: float           # rad, positive nose up
    pitch_rate: float      # rad/s, positive nose-up rotation
    forward_speed: float = math.nan   # m/s along the body x axis (not in DepthPlaneState)


def _unit(q):
    x, y, z, w = (float(v) for v in q)
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if not (math.isfinite(n) and n > 1e-9):
        raise ValueError(f'orientation: not a rotation quaternion (norm {n})')
    return x / n, y / n, z / n, w / n


def rotate(q, v):
    """``v`` (body frame) rotated into the world frame by the quaternion ``q = (x, y, z, w)``
    (the ROS order of geometry_msgs/Quaternion)."""
    x, y, z, w = _unit(q)
    vx, vy, vz = (float(c) for c in v)
    # t = 2 (q_vec x v); v' = v + w t + q_vec x t
    tx, ty, tz = 2.0 * (y * vz - z * vy), 2.0 * (z * vx - x * vz), 2.0 * (x * vy - y * vx)
    return (vx + w * tx + (y * tz - z * ty), vy + w * ty + (z * tx - x * tz),
            vz + w * tz + (x * ty - y * tx))


def body_x_elevation(q):
    """Angle of the body x axis above the world's horizontal plane, rad (ENU: z up)."""
    x, y, z, w = _unit(q)
    up = 2.0 * (x * z - w * y)      # world z component of the body x axis
    return math.asin(max(-1.0, min(1.0, up)))


def marine_pitch(q_enu_flu):
    """theta (positive nose up) of a body FLU attitude in an ENU world: minus the ROS pitch."""
    return body_x_elevation(q_enu_flu)


def marine_pitch_rate(omega_y_flu):
    """q (positive nose up) from the angular velocity about the FLU body y axis (left)."""
    return -float(omega_y_flu)


def vertical_velocity(q_enu_flu, v_body_flu):
    """Upward world velocity, m/s, of a body velocity given in the FLU body frame."""
    return rotate(q_enu_flu, v_body_flu)[2]


def depth_from_odometry(z_enu, datum=0.0):
    """Depth below the surface (positive down) of the ENU height ``z_enu``; ``datum`` is the
    z of the water surface in the same frame."""
    return float(datum) - float(z_enu)


class PressureDepth:
    """Hydrostatic depth from an absolute pressure: (p - p_atm) / (rho g)."""

    def __init__(self, water_density=SEAWATER_DENSITY, gravity=STANDARD_GRAVITY,
                 atmospheric_pressure=STANDARD_ATMOSPHERE):
        for name, v in (('water_density', water_density), ('gravity', gravity)):
            if not (math.isfinite(v) and v > 0.0):
                raise ConfigError(f'{name}: must be > 0, got {v}')
        if not (math.isfinite(atmospheric_pressure) and atmospheric_pressure >= 0.0):
            raise ConfigError(f'atmospheric_pressure: must be >= 0, got {atmospheric_pressure}')
        self.rho, self.g, self.p_atm = float(water_density), float(gravity), \
            float(atmospheric_pressure)

    def __call__(self, pressure):
        return (float(pressure) - self.p_atm) / (self.rho * self.g)


def depth_from_pressure(pressure, water_density=SEAWATER_DENSITY, gravity=STANDARD_GRAVITY,
                        atmospheric_pressure=STANDARD_ATMOSPHERE):
    """Depth, m (positive down), of an absolute pressure in Pa."""
    return PressureDepth(water_density, gravity, atmospheric_pressure)(pressure)


class DepthRateEstimator:
    """Depth rate from successive depth samples: finite difference through a first-order
    low-pass of time constant ``tau`` (s; 0 = the raw difference). The first sample, and a
    sample whose stamp does not advance, give the last estimate (0 at first)."""

    def __init__(self, tau=0.1):
        if not (math.isfinite(tau) and tau >= 0.0):
            raise ConfigError(f'depth_rate_filter: must be >= 0, got {tau}')
        self.tau = float(tau)
        self.reset()

    def reset(self):
        self._last = None
        self.rate = 0.0

    def update(self, t, depth):
        if self._last is not None:
            t0, d0 = self._last
            dt = t - t0
            if dt <= 0.0:
                return self.rate
            raw = (depth - d0) / dt
            a = 1.0 if self.tau == 0.0 else dt / (self.tau + dt)
            self.rate += a * (raw - self.rate)
        self._last = (t, depth)
        return self.rate


def from_odometry(position_z, orientation, linear, angular, datum=0.0):
    """DepthPlaneSample of a nav_msgs/Odometry: pose in an ENU world frame, twist in the FLU
    body frame (child_frame_id), as nav_msgs/Odometry and REP 105 define them."""
    return DepthPlaneSample(
        depth=depth_from_odometry(position_z, datum),
        depth_rate=-vertical_velocity(orientation, linear),
        pitch=marine_pitch(orientation),
        pitch_rate=marine_pitch_rate(angular[1]),
        forward_speed=float(linear[0]))


def from_pressure_imu(depth, depth_rate, orientation, angular):
    """DepthPlaneSample of a depth (from pressure), its rate and a sensor_msgs/Imu attitude
    (ENU world, FLU body, REP 145) and angular velocity (FLU body)."""
    return DepthPlaneSample(depth=float(depth), depth_rate=float(depth_rate),
                            pitch=marine_pitch(orientation),
                            pitch_rate=marine_pitch_rate(angular[1]))

