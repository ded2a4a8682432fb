"""PID (parallel form) with derivative filter, output limits and anti-windup.

u = kp e + I + D, with e = setpoint - measurement,
D: kd times the filtered derivative of -measurement (``derivative_on='measurement'``, the
default: no derivative kick on setpoint steps), or of e (``derivative_on='error'``: the
textbook ISA/parallel form kp + ki/s + kd s/(tf s + 1) acting on e, as MATLAB/Simulink's
one-degree-of-freedom PID Controller block computes it),
I: the integral term itself is the state (a change of ki does not bump the output).

Anti-windup: ``none``, ``clamp`` (conditional integration: the integral does not grow while
the output is saturated in the direction the error pushes; the 'clamping' of Simulink's PID
block, whose default is no output limit and no anti-windup) or ``back_calculation`` (the
integral is pulled back by (u_sat - u) / tracking_time).
"""

from dataclasses import dataclass
import math

from auv_depth_control.backend import SCALAR
from auv_depth_control.exceptions import ConfigError

__all__ = ['PidGains', 'Pid', 'ANTI_WINDUP', 'DERIVATIVE_ON']

ANTI_WINDUP = ('none', 'clamp', 'back_calculation')
DERIVATIVE_ON = ('measurement', 'error')


@dataclass(frozen=True)
class PidGains:
    kp: float = 0.0
    ki: float = 0.0
    kd: float = 0.0
    derivative_filter: float = 0.0  # s, time constant of the first-order derivative filter
    output_min: float = -math.inf
    output_max: float = math.inf
    anti_windup: str = 'back_calculation'
    tracking_time: float = 0.0      # s, back-calculation time constant; 0 = sqrt(Ti Td) or Ti
    name: str = 'pid'
    derivative_on: str = 'measurement'   # measurement | error (textbook form)

    def __post_init__(self):
        n = self.name
        for attr in ('kp', 'ki', 'kd', 'derivative_filter', 'tracking_time'):
            v = getattr(self, attr)
            if not math.isfinite(v):
                raise ConfigError(f'{n}.{attr}: must be finite, got {v}')
            if v < 0.0:
                raise ConfigError(f'{n}.{attr}: must be >= 0, got {v}')
        if math.isnan(self.output_min) or math.isnan(self.output_max) or \
                self.output_min >= self.output_max:
            raise ConfigError(f'{n}.output_min: must be < output_max, got '
                              f'{self.output_min} >= {self.output_max}')
        if self.anti_windup not in ANTI_WINDUP:
            raise ConfigError(f'{n}.anti_windup: must be one of {ANTI_WINDUP}, got '
                              f'{self.anti_windup!r}')
        if self.derivative_on not in DERIVATIVE_ON:
            raise ConfigError(f'{n}.derivative_on: must be one of {DERIVATIVE_ON}, got '
                              f'{self.derivative_on!r}')

    @property
    def effective_tracking_time(self):
        if self.tracking_time > 0.0:
            return self.tracking_time
        if self.ki <= 0.0 or self.kp <= 0.0:
            return 1.0
        ti = self.kp / self.ki
        td = self.kd / self.kp
        # Gains so small that Ti or Ti Td underflow to 0 (hypothesis found kd = 5e-324 and
        # kp = 5e-324) would make the tracking time 0: fall back to Ti, then 1 s; never 0.
        for tt in ((math.sqrt(ti * td) if td > 0.0 else ti), ti):
            if tt > 0.0:
                return tt
        return 1.0


class Pid:
    """Discrete PID; ``update`` is called once per control period.

    Written on an ``ops`` backend (``auv_depth_control.backend``): SCALAR (floats, the node)
    or ARRAY (numpy arrays, one element per case of a batched study), the same arithmetic.
    """

    def __init__(self, gains: PidGains, ops=SCALAR):
        self.ops = ops
        self.gains = gains
        self.reset()

    @property
    def gains(self) -> PidGains:
        return self._gains

    @gains.setter
    def gains(self, gains: PidGains):
        self._gains = gains
        self._tt = gains.effective_tracking_time   # computed once, not every step

    def reset(self, output=None):
        """Clear the state. With ``output`` the reset is bumpless: the next output continues
        from ``output`` (the integral absorbs the proportional and derivative terms)."""
        self._i = 0.0
        self._d = 0.0
        self._y_prev = None
        self._e_prev = None
        self._pending = None if output is None else self.ops.asfloat(output)
        self.output = 0.0 if output is None else self.ops.asfloat(output)
        self.unsaturated = self.output
        self.saturated = False

    def set_gains(self, gains: PidGains):
        """Change gains without a bump: the integral is re-based so the output is continuous."""
        self.gains = gains
        if self._y_prev is not None:   # before the first update there is nothing to continue
            self._pending = self.output

    def update(self, setpoint, measurement, dt, limits=None, rate=None, integrate=True,
               gains=None):
        """One step. ``limits`` (lo, hi) narrows the output range for this step only (used for
        an actuator rate limit, so anti-windup sees the real saturation). ``rate`` (given by
        an observer): the derivative term is kd times it, filtered with the derivative filter,
        instead of the difference of the measurements (then it is the rate of the error, so a
        setpoint that moves with a known rate gives no kick either). ``integrate`` False holds
        the integral this step (integral separation; per element on arrays). ``gains``
        (kp, ki, kd) replaces the gains' three for this step (a gain schedule: floats, or
        arrays on the ARRAY backend); the structure (integral, derivative action on or off)
        stays that of ``self.gains``. No re-basing: the integral term is the state, so a
        change of ki does not move the output."""
        if not dt > 0.0 or not math.isfinite(dt):
            raise ValueError(f'{self.gains.name}: dt must be finite and > 0, got {dt}')
        if not self.ops.all_finite(setpoint, measurement):
            raise ValueError(f'{self.gains.name}: non-finite input (setpoint={setpoint}, '
                             f'measurement={measurement})')
        return self.step(setpoint, measurement, dt, limits, rate, integrate, gains)

    def step(self, setpoint, measurement, dt, limits=None, rate=None, integrate=True,
             gains=None):
        """``update`` without its input checks, for a caller that has checked them (the dual
        loop checks every input once per step): finite setpoint and measurement, dt > 0."""
        o = self.ops
        g = self._gains
        if gains is None:
            kp, ki, kd = g.kp, g.ki, g.kd
            track = None
        else:
            kp, ki, kd = gains
            track = self._tracking(kp, ki, kd, dt)
        lo, hi = g.output_min, g.output_max
        if limits is not None:
            lo, hi = o.maximum(lo, limits[0]), o.minimum(hi, limits[1])
        e = setpoint - measurement
        tf = g.derivative_filter
        if rate is not None and g.kd > 0.0:
            if tf > 0.0:
                self._d = (tf * self._d + kd * rate * dt) / (tf + dt)
            else:
                self._d = kd * rate
        elif g.derivative_on == 'error':
            if self._e_prev is not None and g.kd > 0.0:
                self._d = (tf * self._d + kd * (e - self._e_prev)) / (tf + dt)
            else:
                self._d = 0.0
        elif self._y_prev is not None and g.kd > 0.0:
            self._d = (tf * self._d - kd * (measurement - self._y_prev)) / (tf + dt)
        else:
            self._d = 0.0
        self._y_prev = measurement
        self._e_prev = e
        p = kp * e
        if self._pending is not None:
            self._i = self._pending - p - self._d
            self._pending = None
        u = p + self._i + self._d
        u_sat = o.clip(u, lo, hi)
        self.saturated = u_sat != u
        self.unsaturated = u
        i = self._i
        if g.anti_windup == 'back_calculation' and g.ki > 0.0:
            # (Without integral action there is nothing to wind up, nothing to track.)
            # At most the whole excess per step: a tracking time below dt must not overshoot.
            if track is None:
                track = min(1.0, dt / self._tt)
            i_new = i + (ki * e * dt + (u_sat - u) * track)
        elif g.anti_windup == 'clamp':
            pushing = ((u > hi) & (e > 0.0)) | ((u < lo) & (e < 0.0))
            i_new = o.where(pushing, i, i + ki * e * dt)
        else:
            i_new = i + ki * e * dt
        if integrate is not True:
            i_new = o.where(integrate, i_new, i)
        if g.ki == 0.0:
            # Pure P/PD: keep only the bumpless offset, let it decay with the tracking time.
            if track is None:
                track = min(1.0, dt / self._tt)
            i_new = o.where(self.saturated, i_new, i_new - i_new * track)
        self._i = i_new
        self.output = u_sat
        return u_sat

    def _tracking(self, kp, ki, kd, dt):
        """min(1, dt / Tt) for scheduled gains (``PidGains.effective_tracking_time`` per
        element; the schedule's structure is uniform: kp > 0, ki and kd all > 0 or all 0)."""
        g, o = self.gains, self.ops
        if g.tracking_time > 0.0:
            return min(1.0, dt / g.tracking_time)
        if g.ki <= 0.0:
            return min(1.0, dt / 1.0)
        ti = kp / ki
        tt = o.sqrt(ti * (kd / kp)) if g.kd > 0.0 else ti
        return o.minimum(1.0, dt / tt)

    @property
    def integral(self):
        return self._i
