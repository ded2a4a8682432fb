"""Reference model: shapes the depth target into a reference depth, rate and acceleration.

A critically damped second-order filter (natural frequency ``bandwidth``) written as a cascade
so that its rate and acceleration can be limited exactly:

    v_dem = r_dot + sat_vmax( min(w/2 |r - z|, sqrt(2 a_brake |r - z|)) sign(r - z) )
    a     = sat_amax( 2 w (v_dem - v) + r_ddot )

Unsaturated (and without the braking term) this is z'' = w^2 (r - z) + 2 w (r_dot - z') +
r_ddot: critically damped, no overshoot on a step, and exact tracking of a smooth target whose
rate (and acceleration) are given. The braking term sqrt(2 a_brake |e|), a_brake = 0.9 a_max,
keeps the depth rate one from which the vehicle can stop within the acceleration limit, so a
large step does not overshoot either. Per step of dt the acceleration is also limited so that
the rate does not pass its demand (no chatter), and the rate is clipped to +-v_max: the
reference rate and acceleration are within their limits on every step, a step at t = 0
included (the state starts from the vehicle's depth at rest, not from the target).

The rate limit follows what the vehicle can do: the steady dive rate at the pitch limit is
about U sin(pitch_limit); with ``speed_margin`` > 0 and a speed given to ``step``, the rate
limit is min(max_rate, speed_margin U sin(pitch_limit)). With a table of the pitch the fin can
hold at each speed (``hold_speeds``/``hold_pitch``, from ``design.holdable_pitch``: the steady
dive of the vehicle model with the stern plane at its limit less a control margin), the pitch
in that formula is min(pitch_limit, the holdable pitch at U): at a speed where the fin cannot
hold pitch_limit the reference does not plan a dive rate the vehicle cannot fly. When that
limit drops below the current rate (the vehicle slowed down) the rate comes down at max_accel.
"""

from dataclasses import dataclass
import math
from typing import Any, NamedTuple

from auv_depth_control.backend import SCALAR
from auv_depth_control.exceptions import ConfigError

__all__ = ['ReferenceConfig', 'ReferenceModel', 'ReferenceState']

_BRAKE = 0.8   # braking deceleration as a fraction of max_accel (room for the rate loop's lag)


@dataclass(frozen=True)
class ReferenceConfig:
    enabled: bool = False
    bandwidth: float = 0.5      # rad/s, natural frequency w of the critically damped filter
    max_rate: float = 1.0       # m/s, |reference depth rate| limit
    max_accel: float = 0.1      # m/s^2, |reference acceleration| limit
    speed_margin: float = 0.0   # rate limit <= margin U sin(pitch_limit); 0 = max_rate only
    # The pitch the fin can hold at each speed (design.holdable_pitch): with a table, the rate
    # limit uses min(pitch_limit, hold pitch at U) instead of pitch_limit. Empty = none.
    hold_speeds: tuple = ()     # m/s, strictly increasing
    hold_pitch: tuple = ()      # rad, one per speed, in (0, pi/2)

    def __post_init__(self):
        hs = tuple(float(v) for v in self.hold_speeds)
        hp = tuple(float(v) for v in self.hold_pitch)
        object.__setattr__(self, 'hold_speeds', hs)
        object.__setattr__(self, 'hold_pitch', hp)
        if len(hs) != len(hp):
            raise ConfigError(f'reference.hold_pitch.pitch: {len(hp)} values for {len(hs)} '
                              f'speeds (one per speed)')
        if any(not (math.isfinite(v) and v > 0.0) for v in hs) or \
                any(b <= a for a, b in zip(hs, hs[1:])):
            raise ConfigError(f'reference.hold_pitch.speeds: must be finite, > 0 and strictly '
                              f'increasing, got {list(hs)}')
        if any(not (math.isfinite(v) and 0.0 < v < math.pi / 2) for v in hp):
            raise ConfigError(f'reference.hold_pitch.pitch: each must be in (0, pi/2) rad, got '
                              f'{list(hp)}')
        for name in ('bandwidth', 'max_rate', 'max_accel', 'speed_margin'):
            v = getattr(self, name)
            if not math.isfinite(v):
                raise ConfigError(f'reference.{name}: must be finite, got {v}')
        for name in ('bandwidth', 'max_rate', 'max_accel'):
            if getattr(self, name) <= 0.0:
                raise ConfigError(f'reference.{name}: must be > 0, got {getattr(self, name)}')
        if not 0.0 <= self.speed_margin <= 1.0:
            raise ConfigError(f'reference.speed_margin: must be in [0, 1], got '
                              f'{self.speed_margin}')

    def rate_limit(self, speed: float | None = None, pitch_limit: float = 0.35,
                   ops=SCALAR) -> float:
        """The depth-rate limit (m/s) at forward speed ``speed`` (None: max_rate)."""
        if self.speed_margin > 0.0 and speed is not None:
            if self.hold_speeds:
                return ops.minimum(self.max_rate, self.speed_margin * ops.abs(speed) *
                                   self.sin_pitch_at(ops.abs(speed), pitch_limit, ops))
            return ops.minimum(self.max_rate,
                               self.speed_margin * ops.abs(speed) * math.sin(pitch_limit))
        return self.max_rate

    def sin_pitch_at(self, speed, pitch_limit, ops=SCALAR):
        """sin of the pitch the dive rate is planned from at ``speed``: min(pitch_limit, the
        holdable pitch interpolated linearly in the table, clamped at its ends)."""
        sp, hp = self.hold_speeds, self.hold_pitch
        if ops.array:
            import numpy as np
            return np.sin(np.minimum(np.interp(speed, sp, hp), pitch_limit))
        if speed <= sp[0]:
            th = hp[0]
        elif speed >= sp[-1]:
            th = hp[-1]
        else:
            j = 0
            while sp[j + 1] < speed:
                j += 1
            th = (hp[j + 1] - hp[j]) / (sp[j + 1] - sp[j]) * (speed - sp[j]) + hp[j]
        return math.sin(min(th, pitch_limit))


class ReferenceState(NamedTuple):
    """The reference at one step (a named tuple: built every control step, cheaply)."""

    depth: float
    rate: float
    accel: float


class ReferenceModel:
    """``reset(depth)`` at the vehicle's depth, then ``step(target, dt, ...)`` once per period.
    ``pitch_limit`` (rad) is the controller's, for the speed-derived rate limit."""

    def __init__(self, config: ReferenceConfig, pitch_limit=0.35, ops=SCALAR):
        if not (math.isfinite(pitch_limit) and 0.0 < pitch_limit < math.pi / 2):
            raise ConfigError(f'pitch_limit: must be in (0, pi/2), got {pitch_limit}')
        self.config = config
        self.pitch_limit = float(pitch_limit)
        self._sin_limit = math.sin(self.pitch_limit)
        self.ops = ops
        self.reset(None)

    def reset(self, depth: float | None = None, rate: float = 0.0) -> None:
        """Start at ``depth`` with ``rate`` (None: start at the first target, at rest)."""
        o = self.ops
        self._z: Any = None if depth is None else o.asfloat(depth)   # None until started
        self._v = o.asfloat(rate) if o.array else float(rate)
        self._a = 0.0
        self._target_rate: Any = None

    @property
    def started(self) -> bool:
        return self._z is not None

    @property
    def state(self) -> ReferenceState | None:
        """The reference now, or None before the first step."""
        return None if self._z is None else ReferenceState(self._z, self._v, self._a)

    def step(self, target: float, dt: float, target_rate: float = 0.0,
             speed: float | None = None) -> ReferenceState:
        """Advance by dt toward ``target`` (m) moving at ``target_rate`` (m/s); returns the
        new ReferenceState. Non-finite input raises ValueError and changes nothing."""
        o = self.ops
        if not (o.all_finite(target, target_rate, dt) if speed is None
                else o.all_finite(target, target_rate, dt, speed)):
            raise ValueError(f'reference: non-finite input target={target} '
                             f'target_rate={target_rate} dt={dt} speed={speed}')
        if dt <= 0.0:
            raise ValueError(f'reference: dt must be > 0, got {dt}')
        return self.advance(target, dt, target_rate, speed)

    def advance(self, target, dt, target_rate=0.0, speed=None) -> ReferenceState:
        """``step`` without its input checks, for a caller that has checked them (the dual
        loop checks every input once per step): finite inputs, dt > 0."""
        o = self.ops
        c = self.config
        if self._z is None:
            self._z = o.asfloat(target)
        if c.speed_margin > 0.0 and speed is not None:
            # ReferenceConfig.rate_limit, with sin(pitch_limit) computed once.
            sp = o.abs(speed)
            sn = (c.sin_pitch_at(sp, self.pitch_limit, o) if c.hold_speeds
                  else self._sin_limit)
            vmax = o.minimum(c.max_rate, c.speed_margin * sp * sn)
        else:
            vmax = c.max_rate
        amax = c.max_accel
        w = c.bandwidth
        # Acceleration of the target from its rate (a smooth profile gives it exactly enough;
        # a jump in the rate is an impulse the acceleration limit clips).
        tr = o.clamp(target_rate, -vmax, vmax)
        tacc = 0.0 if self._target_rate is None else (tr - self._target_rate) / dt
        self._target_rate = tr
        e = target - self._z
        k, ab = 0.5 * w, _BRAKE * amax
        lin = ab / (k * k)
        ae = o.abs(e)
        mag = o.where(ae <= lin, k * ae, o.sqrt(2.0 * ab * (ae - 0.5 * lin)))
        v_dem = tr + o.copysign(mag, e)
        v_dem = o.clamp(v_dem, -vmax, vmax)
        v = self._v
        a = 2.0 * w * (v_dem - v) + tacc
        a = o.clamp(a, -amax, amax)
        # Do not pass the demanded rate within one step.
        gap = (v_dem - v) / dt
        a = o.where(((a > 0.0) & (gap >= 0.0) & (a > gap))
                    | ((a < 0.0) & (gap <= 0.0) & (a < gap)), gap, a)
        v_new = o.clamp(v + a * dt, -vmax, vmax)
        v_new = o.clamp(v_new, v - amax * dt, v + amax * dt)
        a = (v_new - v) / dt
        self._z = self._z + 0.5 * (v + v_new) * dt
        self._v, self._a = v_new, a
        return ReferenceState(self._z, self._v, self._a)
