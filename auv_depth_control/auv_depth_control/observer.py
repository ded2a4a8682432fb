"""Depth observer: a discrete Kalman filter on the depth kinematics with a heave disturbance.

State x = [z, theta, w] (depth m positive down, pitch rad positive nose up, constant heave
disturbance m/s positive down), the measured pitch rate q as input:

    z_dot = -U theta + w,   theta_dot = q,   w_dot = 0 (+ random walk)

Measurements: depth (every step), pitch (every step) and, when a navigation system provides
one, the depth rate -U theta + w. Outputs: filtered depth, depth rate (-U theta + w), pitch and
the heave estimate w.

Time-varying rather than steady-state: U changes during a run (speed scheduling), dt may vary
(event-triggered control), the depth-rate measurement comes and goes, and after a reset the
covariance lets the heave estimate converge faster than a steady-state gain would. The filter is
three states with scalar measurement updates (no matrix inverse), written on plain floats: one
step costs a few microseconds of Python, cheaper than numpy on 3x3 arrays. The same code runs on
numpy arrays (``ops=ARRAY``, one element per case: each entry of x and P is then an array).

Noise model: the pitch-rate noise (rad/s std per sample) enters as process noise through the
input; ``depth_process_noise`` (m/s/sqrt(Hz)) covers unmodelled depth motion (heave, waves,
the pitch-to-depth kinematics' error); ``heave_process_noise`` (m/s/sqrt(s)) lets w drift, which
sets how fast a new disturbance is picked up.

Depth noise over speed (``depth_noise_speed`` U_n > 0): below U_n the depth-noise std the
filter assumes grows as depth_noise (U_n / U)^``depth_noise_exponent``. The speed-scheduled
outer loop's gain from depth to pitch grows as 1 / U (it is scaled by the design speed over
U), so with one depth-noise figure the sensor noise reaches the fin 1 / U times more at low
speed (the REMUS 100 at 0.8-1.0 m/s: RMS fin rate 0.21-0.25 rad/s in a hold against 0.07 at
3 m/s). Trusting the depth less there lowers the filter's bandwidth as the loop's gain rises.
At and above U_n the filter is the one above, to the bit.
"""

from dataclasses import dataclass
import math
from typing import Any, cast, NamedTuple

from auv_depth_control.backend import SCALAR
from auv_depth_control.exceptions import ConfigError

__all__ = ['ObserverConfig', 'DepthObserver', 'ObserverEstimate']

_R_MIN = 1e-12   # floor on a measurement variance (a noiseless sensor stays well-posed)
_WAVE_NZ = ((0, 1, 2), (1,), (2,), (3, 4), (3, 4))


@dataclass(frozen=True)
class ObserverConfig:
    enabled: bool = False
    depth_noise: float = 0.02            # m, std of the depth measurement
    pitch_noise: float = 0.001           # rad, std of the pitch measurement
    pitch_rate_noise: float = 0.002      # rad/s, std of the pitch-rate measurement
    depth_rate_noise: float = 0.02       # m/s, std of a measured depth rate (when used)
    use_depth_rate: bool = False         # fuse the state's depth_rate
    depth_process_noise: float = 0.01    # m/s/sqrt(Hz), unmodelled depth motion
    heave_process_noise: float = 0.002   # m/s/sqrt(s), random walk of the heave disturbance
    heave_initial_std: float = 0.1       # m/s, std of w after a reset
    depth_noise_speed: float = 0.0       # m/s, U_n: below it depth_noise x (U_n/U)^exponent
    depth_noise_exponent: float = 1.0    # the exponent of that schedule
    # Wave model (off: the three-state filter above, unchanged)
    wave_enabled: bool = False           # separate the wave-frequency heave
    wave_period: float = 8.0             # s, centre period of the wave model
    wave_damping: float = 0.5            # relative damping of the wave oscillator (band)
    wave_std: float = 0.1                # m/s, std of the wave heave velocity
    wave_feedforward: float = 0.0        # g: the loop adds g zeta_dot_hat / U to the pitch
    # Adaptive wave model (off: the fixed one above): a band signal (the depth the pitch does
    # not explain, 4-20 s band) gives the wave amplitude (its energy gates the wave model and
    # the feed-forward: nothing in calm water) and its period (zero crossings, slow, 4-20 s).
    wave_adaptive: bool = False
    wave_gate_amplitude: float = 0.02    # m: the gate opens from this band amplitude to 2x it
    wave_feedforward_min_speed: float = 0.0   # m/s: the ff fades to 0 from 1.25x it down to it
    wave_feedforward_lead: float = 0.0   # s: the ff uses zeta_dot this far ahead (pitch lag)

    def __post_init__(self):
        for name in ('depth_noise', 'pitch_noise', 'pitch_rate_noise', 'depth_rate_noise',
                     'depth_process_noise', 'heave_process_noise', 'heave_initial_std'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ConfigError(f'observer.{name}: must be finite and >= 0, got {v}')
        if self.depth_noise <= 0.0:
            raise ConfigError('observer.depth_noise: must be > 0 (the filter fuses depth)')
        for name in ('depth_noise_speed', 'depth_noise_exponent', 'wave_feedforward'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ConfigError(f'observer.{name}: must be finite and >= 0, got {v}')
        for name in ('wave_period', 'wave_damping', 'wave_std', 'wave_gate_amplitude'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ConfigError(f'observer.{name}: must be finite and > 0, got {v}')
        for name in ('wave_feedforward_lead', 'wave_feedforward_min_speed'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ConfigError(f'observer.{name}: must be finite and >= 0, got {v}')


class ObserverEstimate(NamedTuple):
    """The filter's estimate (a named tuple: built every control step, cheaply)."""

    depth: float        # m (with the wave model: the depth without the wave motion)
    depth_rate: float   # m/s, -U theta + w
    pitch: float        # rad
    heave: float        # m/s, the constant heave disturbance w
    wave: float = 0.0   # m, the wave-frequency depth motion (wave model on)
    wave_rate: float = 0.0   # m/s, its rate zeta_dot (wave model on)
    wave_ff_rate: float = 0.0   # m/s, the wave rate the feed-forward uses (adaptive: gated,
    #                             faded with the period and predicted ahead by the lead)


class DepthObserver:
    """``update(dt, depth, pitch, pitch_rate, speed, depth_rate=None)`` once per period."""

    def __init__(self, config: ObserverConfig, ops=SCALAR):
        if config.wave_enabled and config.wave_adaptive and ops is not SCALAR:
            raise ConfigError('observer.wave_adaptive: the adaptive wave model runs on the '
                              'scalar filter only (not batched)')
        self.config = config
        self.ops = ops
        self.reset()

    def reset(self) -> None:
        """Forget the state: the next update initializes from its measurements."""
        # Any: None until the first update, then floats (kept plain for speed). The three-state
        # filter keeps x as (z, theta, w) and P as its nine entries row by row (``_pf``); the
        # wave model keeps lists (``_p``).
        self._x: Any = None
        self._p: Any = None
        self._pf: Any = None
        self._q_prev = 0.0
        self._u: Any = None
        c = self.config
        # Adaptive wave model: kinematic depth, HP2 (25 s) and LP2 (3 s) states, energy,
        # zero-crossing tracker, the period in use.
        self._kin = None
        self._hp = [0.0, 0.0]
        self._lp = [0.0, 0.0]
        self._energy = 0.0
        self._t = 0.0
        self._armed = False
        self._t_cross = None
        self._interval = None
        self._periodic = False
        self._period = c.wave_period
        self._gate = 0.0 if c.wave_adaptive else 1.0
        # Per-step constants, computed once (the same floats as computed each step).
        self._rz = c.depth_noise ** 2
        self._rt = max(c.pitch_noise ** 2, _R_MIN)
        self._rd = max(c.depth_rate_noise ** 2, _R_MIN)
        self._sq = c.pitch_rate_noise ** 2
        self._qz = c.depth_process_noise ** 2
        self._qw = c.heave_process_noise ** 2
        self._nspeed = c.depth_noise_speed
        self._nexp = 2.0 * c.depth_noise_exponent   # on the variance

    def depth_variance(self, speed):
        """The depth-measurement variance the filter assumes at ``speed`` (m/s; float or
        array): depth_noise^2, times (U_n / U)^(2 exponent) below U_n = depth_noise_speed."""
        if self._nspeed <= 0.0:
            return self._rz
        o = self.ops
        return self._rz * o.maximum(self._nspeed / speed, 1.0) ** self._nexp

    @property
    def wave_period_estimate(self) -> float:
        """The wave model's period in use, s (wave_period unless wave_adaptive)."""
        return self._period

    @property
    def wave_gate(self) -> float:
        """The adaptive wave model's gate, 0 (calm) to 1 (1 without wave_adaptive)."""
        return self._gate

    @property
    def started(self) -> bool:
        return self._x is not None

    @property
    def covariance(self):
        if self._pf is not None:
            f = self._pf
            return [list(f[0:3]), list(f[3:6]), list(f[6:9])]
        return None if self._p is None else [row[:] for row in self._p]

    def estimate(self) -> ObserverEstimate | None:
        """The current estimate, or None before the first update."""
        if self._x is None or self._u is None:
            return None
        if len(self._x) == 5:
            z, th, w, zeta, zd = self._x
            return ObserverEstimate(z, -self._u * th + w, th, w, zeta, zd, self._ff_rate(zeta, zd))
        z, th, w = self._x
        return ObserverEstimate(z, -self._u * th + w, th, w)

    def update(self, dt: float, depth: float, pitch: float, pitch_rate: float, speed: float,
               depth_rate: float | None = None) -> ObserverEstimate:
        """Predict over dt with the previous pitch rate, then fuse this step's measurements.
        Returns the ObserverEstimate. Non-finite input raises ValueError, state unchanged."""
        o = self.ops
        vals = (dt, depth, pitch, pitch_rate, speed) + (() if depth_rate is None
                                                        else (depth_rate,))
        if not o.all_finite(*vals):
            raise ValueError(f'observer: non-finite input dt={dt} depth={depth} pitch={pitch} '
                             f'pitch_rate={pitch_rate} speed={speed} depth_rate={depth_rate}')
        if dt <= 0.0:
            raise ValueError(f'observer: dt must be > 0, got {dt}')
        return self.step(dt, depth, pitch, pitch_rate, speed, depth_rate)

    def step(self, dt, depth, pitch, pitch_rate, speed, depth_rate=None) -> ObserverEstimate:
        """``update`` without its input checks, for a caller that has checked them (the dual
        loop checks every input once per step): finite inputs, dt > 0."""
        c = self.config
        if c.wave_enabled:
            return self._update_wave(dt, depth, pitch, pitch_rate, speed, depth_rate)
        o = self.ops
        u = o.asfloat(speed)
        if self._x is None:
            self._x = (o.asfloat(depth), o.asfloat(pitch), o.zeros_like(depth))
            rz, rt, rw = self.depth_variance(u), self._rt, c.heave_initial_std ** 2
            self._pf = (rz, 0.0, 0.0, 0.0, rt, 0.0, 0.0, 0.0, rw)
            self._q_prev = o.asfloat(pitch_rate)
            self._u = u
            if depth_rate is not None and c.use_depth_rate:
                self._fuse((0.0, -u, 1.0), depth_rate, self._rd)
            z, th, w = self._x
            return ObserverEstimate(z, -u * th + w, th, w)
        # -- predict with the previous input (held over dt) and the previous speed ----------
        z, th, w = self._x
        uo, q = self._u, self._q_prev
        h2 = 0.5 * dt * dt
        z = z + dt * (w - uo * th) - uo * h2 * q
        th = th + dt * q
        # F = [[1, -U dt, dt], [0, 1, 0], [0, 0, 1]]; first row of A = F P, then P' = A F^T.
        p00, p01, p02, p10, p11, p12, p20, p21, p22 = self._pf
        f01, f02 = -uo * dt, dt
        a00 = p00 + f01 * p10 + f02 * p20
        a01 = p01 + f01 * p11 + f02 * p21
        a02 = p02 + f01 * p12 + f02 * p22
        p00 = a00 + a01 * f01 + a02 * f02
        p01 = a01
        p02 = a02
        # Process noise: the pitch-rate noise through the input column g = [-U dt^2/2, dt, 0],
        # unmodelled depth motion and the random walk of w.
        sq = self._sq
        g0, g1 = -uo * h2, dt
        p00 += sq * g0 * g0 + self._qz * dt
        p01 += sq * g0 * g1
        p11 += sq * g1 * g1
        p22 += self._qw * dt
        self._u = u
        self._q_prev = o.asfloat(pitch_rate)
        # -- measurement updates (scalar, sequential): depth (h = e0), then pitch (h = e1),
        # on P' = [[p00, p01, p02], [p01, p11, p12], [p02, p12, p22]]. For h a unit vector
        # e_i: P h = column i, h.P h = P[i][i], K = P h / (P[i][i] + r).
        s = p00 + (self._rz if self._nspeed <= 0.0 else self.depth_variance(u))
        k0, k1, k2 = p00 / s, p01 / s, p02 / s
        innov = depth - z
        z, th, w = z + k0 * innov, th + k1 * innov, w + k2 * innov
        q00, q01, q02 = p00 - k0 * p00, p01 - k0 * p01, p02 - k0 * p02
        q10, q11, q12 = p01 - k1 * p00, p11 - k1 * p01, p12 - k1 * p02
        q20, q21, q22 = p02 - k2 * p00, p12 - k2 * p01, p22 - k2 * p02
        s = q11 + self._rt
        k0, k1, k2 = q01 / s, q11 / s, q21 / s
        innov = pitch - th
        z, th, w = z + k0 * innov, th + k1 * innov, w + k2 * innov
        self._x = (z, th, w)
        self._pf = (q00 - k0 * q01, q01 - k0 * q11, q02 - k0 * q21,
                    q10 - k1 * q01, q11 - k1 * q11, q12 - k1 * q21,
                    q20 - k2 * q01, q21 - k2 * q11, q22 - k2 * q21)
        if depth_rate is not None and c.use_depth_rate:
            self._fuse((0.0, -u, 1.0), depth_rate, self._rd)
            z, th, w = self._x
        return ObserverEstimate(z, -u * th + w, th, w)

    def _fuse(self, h, y, r):
        """Fuse the measurement y = h.x + v, var(v) = r (three-state filter)."""
        f, x = self._pf, self._x
        p = (f[0:3], f[3:6], f[6:9])
        ph = [p[i][0] * h[0] + p[i][1] * h[1] + p[i][2] * h[2] for i in range(3)]
        s = h[0] * ph[0] + h[1] * ph[1] + h[2] * ph[2] + r
        k = [v / s for v in ph]
        innov = y - (h[0] * x[0] + h[1] * x[1] + h[2] * x[2])
        self._x = tuple(x[i] + k[i] * innov for i in range(3))
        # P - K (P h)^T, symmetric by construction (K = P h / s).
        self._pf = tuple(p[i][j] - k[i] * ph[j] for i in range(3) for j in range(3))

    # -- the wave model ------------------------------------------------------------------
    def _wave_transition(self, dt):
        """Exact transition (2x2) of the wave oscillator over dt, cached per dt."""
        if getattr(self, '_phi_dt', None) != (dt, self._period):
            c = self.config
            w0 = 2.0 * math.pi / self._period
            a = [[0.0, 1.0], [-w0 * w0, -2.0 * c.wave_damping * w0]]
            # expm of the 2x2 by scaling and squaring of its Taylor series (no scipy import
            # on the node's path; 2x2, so exact to rounding).
            k = max(0, int(math.ceil(math.log2(max(1e-300, dt * (w0 * w0 + 2.0 * w0)))) + 4))
            h = dt / 2.0 ** k
            m = [[a[i][j] * h for j in range(2)] for i in range(2)]
            e = [[1.0, 0.0], [0.0, 1.0]]
            term = [[1.0, 0.0], [0.0, 1.0]]
            for n in range(1, 12):
                term = [[sum(term[i][r] * m[r][j] for r in range(2)) / n for j in range(2)]
                        for i in range(2)]
                e = [[e[i][j] + term[i][j] for j in range(2)] for i in range(2)]
            for _ in range(k):
                e = [[sum(e[i][r] * e[r][j] for r in range(2)) for j in range(2)]
                     for i in range(2)]
            self._phi, self._phi_dt = e, (dt, self._period)
        return self._phi

    def _update_wave(self, dt, depth, pitch, pitch_rate, speed, depth_rate):
        """The filter with the wave model: x = [z, theta, w, zeta, zeta_dot], the measured
        depth z + zeta, zeta the wave motion (a second-order oscillator at 2 pi / wave_period
        with damping wave_damping, driven by noise: it takes the wave band, and only it, out
        of the depth the loops see). The depth rate measured by a navigation system is
        -U theta + w + zeta_dot."""
        o, c = self.ops, self.config
        u = o.asfloat(speed)
        if c.wave_adaptive:
            self._track(dt, depth, pitch, u)
        w0 = 2.0 * math.pi / self._period
        wstd = c.wave_std * max(self._gate, 0.02)
        if self._x is None:
            zero = o.zeros_like(depth)
            self._x = [o.asfloat(depth), o.asfloat(pitch), zero, zero, zero]
            sz = wstd / w0   # std of the wave displacement
            diag = (self.depth_variance(u), max(c.pitch_noise ** 2, _R_MIN),
                    c.heave_initial_std ** 2, sz * sz, wstd ** 2)
            self._p = [[diag[i] if i == j else 0.0 for j in range(5)] for i in range(5)]
            self._q_prev = o.asfloat(pitch_rate)
            self._u = u
        else:
            z, th, w, zeta, zd = self._x
            uo, q = self._u, self._q_prev
            h2 = 0.5 * dt * dt
            phi = self._wave_transition(dt)
            self._x = [z + dt * (w - uo * th) - uo * h2 * q, th + dt * q, w,
                       phi[0][0] * zeta + phi[0][1] * zd, phi[1][0] * zeta + phi[1][1] * zd]
            # F = blockdiag([[1, -U dt, dt], [0, 1, 0], [0, 0, 1]], phi): P' = F P F^T + Q
            p = self._p
            f01 = -uo * dt
            fr = [[1.0, f01, dt, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0, 0.0],
                  [0.0, 0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, phi[0][0], phi[0][1]],
                  [0.0, 0.0, 0.0, phi[1][0], phi[1][1]]]
            nz = _WAVE_NZ   # the structurally non-zero entries of each row of F
            a = [[sum(fr[i][k] * p[k][j] for k in nz[i]) for j in range(5)] for i in range(5)]
            pn = [[sum(a[i][k] * fr[j][k] for k in nz[j]) for j in range(5)] for i in range(5)]
            sq = c.pitch_rate_noise ** 2
            g0, g1 = -uo * h2, dt
            pn[0][0] = pn[0][0] + sq * g0 * g0 + c.depth_process_noise ** 2 * dt
            pn[0][1] = pn[0][1] + sq * g0 * g1
            pn[1][0] = pn[1][0] + sq * g0 * g1
            pn[1][1] = pn[1][1] + sq * g1 * g1
            pn[2][2] = pn[2][2] + c.heave_process_noise ** 2 * dt
            # White noise driving zeta_ddot so that the stationary std of zeta_dot is
            # wave_std: intensity 4 damping w0 wave_std^2.
            pn[4][4] = pn[4][4] + 4.0 * c.wave_damping * w0 * wstd ** 2 * dt
            self._p = pn
            self._u = u
            self._q_prev = o.asfloat(pitch_rate)
        self._fuse_n((1.0, 0.0, 0.0, 1.0, 0.0), depth, self.depth_variance(u))
        self._fuse_n((0.0, 1.0, 0.0, 0.0, 0.0), pitch, max(c.pitch_noise ** 2, _R_MIN))
        if depth_rate is not None and c.use_depth_rate:
            self._fuse_n((0.0, -u, 1.0, 0.0, 1.0), depth_rate,
                         max(c.depth_rate_noise ** 2, _R_MIN))
        return cast(ObserverEstimate, self.estimate())

    def _track(self, dt, depth, pitch, u):
        """The adaptive wave model's band signal b: the measured depth minus the depth the
        pitch explains (integral of -U theta), through a second-order high-pass at 25 s (a
        ramp, i.e. a constant heave, gives 0) and a second-order low-pass at 3 s. Its energy
        (30 s average) gives the gate's target (0 below wave_gate_amplitude, 1 from twice it,
        and 0 unless the motion is periodic: two successive upward zero-crossing intervals,
        armed below -b_rms/2, within 4-20 s and agreeing within 25 %, the last under 25 s
        ago); the gate slews to it at 0.1/s. The periodic intervals give the period: the first
        taken whole, then averaged with weight 0.2 while the gate is open."""
        c = self.config
        depth, pitch, u = float(depth), float(pitch), float(u)
        if self._kin is None:
            self._kin = depth
        self._kin += -u * pitch * dt
        r = depth - self._kin
        self._t += dt
        wh, wl, zt = 2.0 * math.pi / 25.0, 2.0 * math.pi / 3.0, 0.7071
        x1, x2 = self._hp
        y = r - wh * wh * x1 - 2.0 * zt * wh * x2   # = x2', the high-passed residual
        x2 = x2 + dt * y
        x1 = x1 + dt * x2
        self._hp = [x1, x2]
        l1, l2 = self._lp
        l2 = l2 + dt * (wl * wl * (y - l1) - 2.0 * zt * wl * l2)
        l1 = l1 + dt * l2
        self._lp = [l1, l2]
        b = l1
        self._energy += min(1.0, dt / 30.0) * (b * b - self._energy)
        amp = math.sqrt(2.0 * self._energy)
        if self._t >= 10.0:   # after the filters' start transient
            if b < -0.5 * amp / 1.4142:
                self._armed = True
            elif b > 0.0 and self._armed:
                self._armed = False
                if self._t_cross is not None:
                    t = self._t - self._t_cross
                    last, self._interval = self._interval, t
                    # Periodic: two successive crossing intervals in 4-20 s that agree within
                    # 25 % (a heave change or a manoeuvre gives one transient, not a period).
                    self._periodic = (4.0 <= t <= 20.0 and last is not None
                                      and abs(t - last) < 0.25 * last)
                    if self._periodic and self._gate > 0.5:
                        self._period += 0.2 * (t - self._period)
                    elif self._periodic and amp > c.wave_gate_amplitude:
                        self._period = min(20.0, max(4.0, 0.5 * (t + last)))
                self._t_cross = self._t
            if self._t_cross is not None and self._t - self._t_cross > 25.0:
                self._periodic = False
        a0 = c.wave_gate_amplitude
        target = min(1.0, max(0.0, (amp - a0) / a0)) if self._periodic else 0.0
        # The gate moves toward its target at most 1/10 per second.
        step = 0.1 * dt
        self._gate = min(target, self._gate + step) if target > self._gate \
            else max(target, self._gate - step)

    def _ff_rate(self, zeta, zd):
        """The wave rate the feed-forward uses: without wave_adaptive zeta_dot; with it, the
        gate times a speed factor (0 at or below wave_feedforward_min_speed, 1 from 1.25x it:
        where the fin cannot follow the wave the feed-forward only saturates it) times
        zeta_dot predicted wave_feedforward_lead ahead on the oscillator at the estimated
        period, cos(w tau) zeta_dot - w sin(w tau) zeta (the pitch loop's lag)."""
        c = self.config
        if not c.wave_adaptive:
            return zd
        u, umin = float(self._u), c.wave_feedforward_min_speed
        speed = 1.0 if umin <= 0.0 else min(1.0, max(0.0, (u - umin) / (0.25 * umin)))
        gain = self._gate * speed
        if gain <= 0.0:
            return 0.0
        w0, tau = 2.0 * math.pi / self._period, c.wave_feedforward_lead
        return gain * (math.cos(w0 * tau) * zd - w0 * math.sin(w0 * tau) * zeta)

    def _fuse_n(self, h, y, r):
        p, x = self._p, self._x
        n = len(x)
        idx = [i for i in range(n) if not (isinstance(h[i], float) and h[i] == 0.0)]
        ph = [sum(p[i][j] * h[j] for j in idx) for i in range(n)]
        s = sum(h[i] * ph[i] for i in idx) + r
        k = [v / s for v in ph]
        innov = y - sum(h[i] * x[i] for i in idx)
        self._x = [x[i] + k[i] * innov for i in range(n)]
        self._p = [[p[i][j] - k[i] * ph[j] for j in range(n)] for i in range(n)]
