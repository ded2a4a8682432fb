"""Phase-lead compensator C(s) = K (T s + 1) / (alpha T s + 1), discretized with Tustin."""

from dataclasses import dataclass
import math

from auv_depth_control.backend import SCALAR
from auv_depth_control.exceptions import ConfigError

__all__ = ['LeadConfig', 'LeadCompensator']


@dataclass(frozen=True)
class LeadConfig:
    # No defaults: the values are parameters (lead.gain, lead.time_constant, lead.alpha).
    gain: float              # K, dimensionless (rad of pitch per rad of fuzzy output)
    time_constant: float     # T, s
    alpha: float             # 0 < alpha < 1: pole at 1/(alpha T), zero at 1/T

    def __post_init__(self):
        for name in ('gain', 'time_constant', 'alpha'):
            if not math.isfinite(getattr(self, name)):
                raise ConfigError(f'lead.{name}: must be finite')
        if self.time_constant <= 0.0:
            raise ConfigError(f'lead.time_constant: must be > 0, got {self.time_constant}')
        if not 0.0 < self.alpha < 1.0:
            raise ConfigError(f'lead.alpha: must be in (0, 1) for a lead, got {self.alpha}')

    @property
    def max_phase_lead(self):
        """Maximum phase lead (rad), reached at w = 1 / (T sqrt(alpha))."""
        return math.asin((1.0 - self.alpha) / (1.0 + self.alpha))


class LeadCompensator:
    """y[k] = b0 u[k] + b1 u[k-1] - a1 y[k-1], from Tustin at a fixed step dt; on floats or
    on arrays (``ops``, see ``auv_depth_control.backend``)."""

    def __init__(self, config: LeadConfig, dt: float, ops=SCALAR):
        self.ops = ops
        if not (math.isfinite(dt) and dt > 0.0):
            raise ConfigError(f'dt: must be > 0, got {dt}')
        self.config, self.dt = config, float(dt)
        k, t, a = config.gain, config.time_constant, config.alpha
        # scipy.signal imported here: it costs about 2 s of CPU to import, and every process
        # that loads the controller would pay it at start-up (the lead is built once).
        from scipy.signal import cont2discrete
        num, den, _ = cont2discrete(([k * t, k], [a * t, 1.0]), self.dt, method='bilinear')
        num = num.ravel()
        self.b0, self.b1 = float(num[0] / den[0]), float(num[1] / den[0])
        self.a1 = float(den[1] / den[0])
        self.reset()

    def reset(self, u=0.0, y=None):
        """Set the state as if the input had been ``u`` for ever (output K u), or, given ``y``,
        so that the next output is ``y`` when the input stays at ``u`` (bumpless)."""
        u = self._u = self.ops.asfloat(u)
        self._y = self.config.gain * u if y is None else self.ops.asfloat(y)
        # Transposed direct form: y[k] = b0 u[k] + s, s = b1 u[k-1] - a1 y[k-1]. The next
        # output for input u is b0 u + s = y, for any a1 (a1 = 0 when dt = 2 alpha T).
        self._s = self._y - self.b0 * u

    def __call__(self, u):
        y = self.b0 * u + self._s
        self._s = self.b1 * u - self.a1 * y
        self._u, self._y = u, y
        return y

    @property
    def output(self):
        """The last output (after a bumpless reset: the ``y`` it was given)."""
        return self._y
