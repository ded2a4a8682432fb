"""Discrete-time depth-plane simulator: exact ZOH model, actuator, disturbances, sensor noise.

One ``DepthPlanePlant`` is what both the ``plant_sim`` node and the in-process closed-loop
simulator step. Pure numpy/scipy, no ROS.
"""

from dataclasses import dataclass, replace
import math

import numpy as np

from auv_depth_control.exceptions import ConfigError
from auv_depth_control.model import discretize_zoh, PlantModel

__all__ = ['ActuatorConfig', 'DisturbanceConfig', 'NoiseConfig', 'Measurement', 'DepthPlanePlant',
           'limit_command', 'sensor_readings']


def _check(name, value, low=-math.inf, high=math.inf, low_open=False):
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(f'{name}: must be finite, got {value}')
    if value < low or (low_open and value == low) or value > high:
        raise ConfigError(f'{name}: must be in {"(" if low_open else "["}{low}, {high}], '
                          f'got {value}')
    return value


@dataclass(frozen=True)
class ActuatorConfig:
    """Stern-plane actuator. A value of 0 switches the corresponding effect off."""

    limit: float = 0.0        # rad, |delta_s| <= limit
    rate_limit: float = 0.0   # rad/s
    time_constant: float = 0.0  # s, first-order lag

    def __post_init__(self):
        _check('actuator.limit', self.limit, 0.0)
        _check('actuator.rate_limit', self.rate_limit, 0.0)
        _check('actuator.time_constant', self.time_constant, 0.0)


@dataclass(frozen=True)
class DisturbanceConfig:
    """Step disturbances, each active from its start time (s of simulation time)."""

    output_depth: float = 0.0          # m, added to the measured depth (paper Fig 9(d))
    output_depth_start: float = 0.0
    pitch_moment: float = 0.0          # N m, added to the pitch equation
    pitch_moment_start: float = 0.0
    heave_rate: float = 0.0            # m/s, constant sinking (positive down)
    heave_rate_start: float = 0.0
    speed_scale: float = 1.0           # forward speed x this from speed_scale_start (a_z = -U)
    speed_scale_start: float = 0.0

    def __post_init__(self):
        for name in ('output_depth', 'output_depth_start', 'pitch_moment',
                     'pitch_moment_start', 'heave_rate', 'heave_rate_start',
                     'speed_scale_start'):
            _check(f'disturbance.{name}', getattr(self, name))
        _check('disturbance.speed_scale', self.speed_scale, 0.0, low_open=True)


@dataclass(frozen=True)
class NoiseConfig:
    depth_std: float = 0.0   # m, white Gaussian on the measured depth
    depth_bias: float = 0.0  # m
    seed: int = 0
    pitch_std: float = 0.0       # rad, white Gaussian on the measured pitch
    pitch_rate_std: float = 0.0  # rad/s, white Gaussian on the measured pitch rate

    def __post_init__(self):
        _check('noise.depth_std', self.depth_std, 0.0)
        _check('noise.depth_bias', self.depth_bias)
        _check('noise.pitch_std', self.pitch_std, 0.0)
        _check('noise.pitch_rate_std', self.pitch_rate_std, 0.0)


@dataclass(frozen=True)
class Measurement:
    t: float
    depth: float       # m, positive down (with noise, bias and output disturbance)
    depth_rate: float  # m/s, positive descending
    pitch: float       # rad, positive nose up
    pitch_rate: float  # rad/s
    speed: float = math.nan   # m/s, true forward speed U


def limit_command(actuator, cmd, prev, dt):
    """The stern-plane command after the actuator's amplitude and rate limits, from the
    previous limited command ``prev`` over ``dt``; a non-finite command holds ``prev`` (never
    integrate it). Shared by every plant (linear and REMUS)."""
    if not math.isfinite(cmd):
        cmd = prev
    if actuator.limit > 0.0:
        cmd = min(max(cmd, -actuator.limit), actuator.limit)
    if actuator.rate_limit > 0.0:
        step = actuator.rate_limit * dt
        cmd = min(max(cmd, prev - step), prev + step)
    return cmd


def sensor_readings(t, z, theta, q, disturbance, noise, rng):
    """(depth, pitch, pitch rate) as the sensors read them at ``t`` from the true z, theta,
    q: depth bias and output disturbance, then white noise drawn from ``rng`` in a fixed order
    (depth, pitch, pitch rate; a zero std draws nothing). Shared by every plant."""
    depth = z + noise.depth_bias
    if t >= disturbance.output_depth_start:
        depth += disturbance.output_depth
    if noise.depth_std > 0.0:
        depth += noise.depth_std * float(rng.standard_normal())
    if noise.pitch_std > 0.0:
        theta += noise.pitch_std * float(rng.standard_normal())
    if noise.pitch_rate_std > 0.0:
        q += noise.pitch_rate_std * float(rng.standard_normal())
    return depth, theta, q


class DepthPlanePlant:
    """Steps the depth-plane model by a fixed ``dt`` with the stern-plane command held (ZOH).

    With an actuator lag the actuator state is part of the exactly discretized system, so the
    lag is exact too; amplitude and rate limits act on the command before the lag. A forward
    speed change (``disturbance.speed_scale``) switches to the model with a_z scaled from its
    start time (a second exact discretization).
    """

    def __init__(self, model: PlantModel, dt: float, actuator=ActuatorConfig(),
                 disturbance=DisturbanceConfig(), noise=NoiseConfig(), x0=(0.0, 0.0, 0.0)):
        self.model = model
        self.dt = _check('dt', dt, 0.0, low_open=True)
        self.actuator = actuator
        self.disturbance = disturbance
        self.noise = noise
        self._ad, self._bd, self._n = self._discretize(model)
        self._a_z = model.coefficients[3]
        self._changed = None
        if disturbance.speed_scale != 1.0:
            sc = model.scale
            changed = replace(model, scale=(sc[0], sc[1], sc[2],
                                            sc[3] * disturbance.speed_scale))
            self._changed = self._discretize(changed)[:2] + (changed.coefficients[3],)
        self.reset(x0)

    def _discretize(self, model):
        a, b = model.matrices()
        tau = self.actuator.time_constant
        if tau > 0.0:
            # Augment with the actuator state delta: delta_dot = (c - delta) / tau.
            a4 = np.zeros((4, 4))
            a4[:3, :3] = a
            a4[:3, 3] = b[:, 0]
            a4[3, 3] = -1.0 / tau
            b4 = np.zeros((4, 3))
            b4[3, 0] = 1.0 / tau
            b4[:3, 1:] = b[:, 1:]
            ad, bd = discretize_zoh(a4, b4, self.dt)
        else:
            ad, bd = discretize_zoh(a, b, self.dt)
        return ad.tolist(), bd.tolist(), ad.shape[0]

    def reset(self, x0=(0.0, 0.0, 0.0), t=0.0):
        q, z, theta = (float(v) for v in x0)
        self._x = [q, z, theta, 0.0][:self._n]
        self._delta = 0.0          # actual stern-plane angle (after the actuator)
        self._cmd = 0.0            # command after amplitude and rate limits
        self._steps = 0
        self._t0 = float(t)
        self._rng = np.random.default_rng(self.noise.seed)

    @property
    def t(self):
        return self._t0 + self._steps * self.dt

    @property
    def state(self):
        """True state (q, z, theta)."""
        return tuple(self._x[:3])

    @property
    def delta_s(self):
        """Actual stern-plane angle (rad)."""
        return self._x[3] if self._n == 4 else self._delta

    @property
    def speed(self):
        """True forward speed U (m/s) now: -a_z of the model in force."""
        d = self.disturbance
        if self._changed is not None and self.t >= d.speed_scale_start:
            return -self._changed[2]
        return -self._a_z

    def step(self, delta_cmd):
        """Advance one step of dt with ``delta_cmd`` (rad) held; returns the new time."""
        t = self.t
        d = self.disturbance
        self._cmd = limit_command(self.actuator, float(delta_cmd), self._cmd, self.dt)
        u = (self._cmd,
             d.pitch_moment if t >= d.pitch_moment_start else 0.0,
             d.heave_rate if t >= d.heave_rate_start else 0.0)
        if self._n == 3:
            self._delta = u[0]
        x, ad, bd = self._x, self._ad, self._bd
        if self._changed is not None and t >= d.speed_scale_start:
            ad, bd = self._changed[0], self._changed[1]
        self._x = [sum(ar[j] * x[j] for j in range(self._n))
                   + br[0] * u[0] + br[1] * u[1] + br[2] * u[2]
                   for ar, br in zip(ad, bd)]
        self._steps += 1
        return self.t

    def measure(self):
        """Sensor reading at the current time."""
        t = self.t
        q, z, theta = self._x[:3]
        d = self.disturbance
        heave = d.heave_rate if t >= d.heave_rate_start else 0.0
        speed = self.speed
        depth, pitch, pitch_rate = sensor_readings(t, z, theta, q, d, self.noise, self._rng)
        return Measurement(t=t, depth=depth, depth_rate=-speed * theta + heave, pitch=pitch,
                           pitch_rate=pitch_rate, speed=speed)
