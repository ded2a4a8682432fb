"""Depth reference generator: step sequences and sinusoids, rate-limited, within depth limits."""

from dataclasses import dataclass
import math

from auv_depth_control.exceptions import ConfigError

__all__ = ['PROFILES', 'SetpointConfig', 'SetpointGenerator']

PROFILES = ('steps', 'sinusoid')


@dataclass(frozen=True)
class SetpointConfig:
    profile: str = 'steps'
    initial_depth: float = 0.0     # m, reference before the first step
    step_times: tuple = (0.0,)     # s, increasing
    step_depths: tuple = (10.0,)   # m, one per step time
    sine_offset: float = 10.0      # m
    sine_amplitude: float = 5.0    # m
    sine_period: float = 60.0      # s
    max_rate: float = 0.0          # m/s, limit on the reference's rate of change (0 = off)
    min_depth: float = 0.0         # m
    max_depth: float = 100.0       # m

    def __post_init__(self):
        if self.profile not in PROFILES:
            raise ConfigError(f'setpoint.profile: must be one of {PROFILES}, got '
                              f'{self.profile!r}')
        for name in ('initial_depth', 'sine_offset', 'sine_amplitude', 'sine_period',
                     'max_rate', 'min_depth', 'max_depth'):
            if not math.isfinite(getattr(self, name)):
                raise ConfigError(f'setpoint.{name}: must be finite')
        if len(self.step_times) != len(self.step_depths):
            raise ConfigError(f'setpoint.step_depths: {len(self.step_depths)} depths for '
                              f'{len(self.step_times)} step times')
        if not all(math.isfinite(v) for v in tuple(self.step_times) + tuple(self.step_depths)):
            raise ConfigError('setpoint.step_times: entries must be finite')
        if any(b <= a for a, b in zip(self.step_times, self.step_times[1:])):
            raise ConfigError(f'setpoint.step_times: must be increasing, got '
                              f'{list(self.step_times)}')
        if self.sine_period <= 0.0:
            raise ConfigError(f'setpoint.sine_period: must be > 0, got {self.sine_period}')
        if self.max_rate < 0.0:
            raise ConfigError(f'setpoint.max_rate: must be >= 0, got {self.max_rate}')
        if self.max_depth <= self.min_depth:
            raise ConfigError(f'setpoint.max_depth: must be > min_depth '
                              f'({self.max_depth} <= {self.min_depth})')


class SetpointGenerator:
    """``sample(t)`` gives (depth, depth_rate, clamped) for increasing times t.

    With ``max_rate`` a step profile starts at ``initial_depth`` on the first sample, whatever
    the step times, and every step (one at t = 0 included) becomes a ramp of slope max_rate.
    """

    def __init__(self, config: SetpointConfig):
        self.config = config
        self._t = None
        self._z = None

    def raw(self, t):
        """Unlimited reference and its rate at time t."""
        c = self.config
        if c.profile == 'sinusoid':
            w = 2.0 * math.pi / c.sine_period
            return c.sine_offset + c.sine_amplitude * math.sin(w * t), \
                c.sine_amplitude * w * math.cos(w * t)
        z = c.initial_depth
        for ts, zs in zip(c.step_times, c.step_depths):
            if t >= ts:
                z = zs
        return z, 0.0

    def sample(self, t):
        c = self.config
        z, rate = self.raw(t)
        if c.max_rate > 0.0 and self._t is None and c.profile == 'steps':
            # The reference starts at initial_depth: a step at or before the first sample
            # (t = 0 included) ramps from there at max_rate like any later step.
            self._t, self._z = t, c.initial_depth
        if c.max_rate > 0.0 and self._t is not None and t >= self._t:
            step = c.max_rate * (t - self._t)
            lim = min(max(z, self._z - step), self._z + step)
            if lim != z:
                rate = math.copysign(c.max_rate, lim - self._z) if t > self._t else 0.0
            z = lim
        if c.max_rate > 0.0:
            # The reference never moves faster than max_rate, nor may its reported rate (the
            # first sample and samples where the reference meets the raw profile again).
            rate = min(max(rate, -c.max_rate), c.max_rate)
        clamped = not (c.min_depth <= z <= c.max_depth)
        if clamped:
            z = min(max(z, c.min_depth), c.max_depth)
            rate = 0.0
        self._t, self._z = t, z
        return z, rate, clamped
