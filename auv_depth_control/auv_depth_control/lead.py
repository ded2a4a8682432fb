"""Phase-lead compensator C(s) = K (T s + 1) / (alpha T s + 1), discretized with Tustin."""

from dataclasses import dataclass
import math

from auv_depth_control.backend import SCALAR
from auv_depth_control.exceptions import ConfigError

__all__ = ['LeadConfig', 'LeadCompensator', 'tustin_first_order']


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


def tustin_first_order(n1, n0, d1, dt):
    """(b0, b1, a1) of y[k] = b0 u[k] + b1 u[k-1] - a1 y[k-1], the Tustin (bilinear)
    discretization at the step ``dt`` of (n1 s + n0) / (d1 s + 1), d1 != 0.

    The same floating-point operations, in the same order, as ``scipy.signal.cont2discrete(
    ([n1, n0], [d1, 1.0]), dt, method='bilinear')`` (tf2ss, the generalized bilinear transform
    with alpha = 1/2, ss2tf) for this one-state system, so the coefficients are those bits
    (test_lead.py compares them over random systems). scipy.signal is not imported: it costs
    about 0.6 s of CPU, in every process that builds a controller."""
    # tf2ss of the normalized transfer function (den / den[0]): x' = A x + u, y = C x + D u
    den1 = 1.0 / d1
    num0, num1 = n1 / d1, n0 / d1
    a, c, d = -den1, num1 - num0 * den1, num0
    # gbt, alpha = 1/2 (1x1 solves are divisions)
    ima = 1.0 - 0.5 * dt * a
    ad = (1.0 + (1.0 - 0.5) * dt * a) / ima
    bd = dt * 1.0 / ima
    cd = c / ima
    dd = d + 0.5 * (c * bd)
    # ss2tf: den = poly(ad) = [1, -ad]; num = poly(ad - bd cd) + (dd - 1) den
    den = -ad
    b0 = 1.0 + (dd - 1.0) * 1.0
    b1 = -(ad - bd * cd) + (dd - 1.0) * den
    return float(b0 / 1.0), float(b1 / 1.0), float(den / 1.0)


class LeadCompensator:
    """y[k] = b0 u[k] + b1 u[k-1] - a1 y[k-1], from Tustin at a fixed step dt; on floats or
    on arrays (``ops``, see ``auv_depth_control.backend``)."""

    def __init__(self, config: LeadConfig, dt: float, ops=SCALAR):
        self.ops = ops
        if not (math.isfinite(dt) and dt > 0.0):
            raise ConfigError(f'dt: must be > 0, got {dt}')
        self.config, self.dt = config, float(dt)
        k, t, a = config.gain, config.time_constant, config.alpha
        self.b0, self.b1, self.a1 = tustin_first_order(k * t, k, a * t, self.dt)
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
