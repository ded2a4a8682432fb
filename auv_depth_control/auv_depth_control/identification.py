"""Identification of the depth plane from recorded runs (pure numpy/scipy, no ROS).

The manoeuvre (``Multisine``, ``ExcitationInjector``) adds a bounded stern-plane excitation to
the controller's own command while the depth loop holds a depth, and hands back to the bare
controller (abort to the hold) as soon as the depth leaves its band, the pitch its bound, or the
state goes stale. Why a multisine on the stern plane:

- on the stern plane (after the controller), not on the pitch or depth reference: the
  reference model and the outer loop would low-pass a reference excitation below the pitch
  mode, which is what has to be seen; an input excitation reaches the fin at every frequency
  and the closed loop still holds the depth at low frequency;
- a Schroeder-phased multisine, not a PRBS or doublets: its power sits exactly on the chosen
  band (the pitch mode and the inner crossover, here 0.1-2.1 rad/s by default), nothing above
  it to shake the fin for nothing, a low crest factor, a peak bounded exactly by ``amplitude``,
  and it is periodic, so several periods average the sensor noise.

``fit_segment`` fits, by output error (``scipy.optimize.least_squares`` on the simulated
response to the recorded stern-plane angle), one of two structures:

- ``pitch``: q_dot = a_q q + a_theta theta + b_delta delta_s + c_q (the paper's form);
- ``heave_pitch``: the same with the heave velocity w = z_dot + U theta as a state, rows
  w_dot = Z_w w + Z_q q + Z_theta theta + Z_delta delta_s + c_w and q_dot = M_w w + ... (a
  vehicle whose pitch and heave couple, as the REMUS 100 does), residualized (w_dot = 0) into
  the structured form the plant and the design tool take, as ``remus.linearize`` does.

Output error is consistent in closed loop when the sensor noise is white and there is no
process noise on pitch: the simulated response depends only on the recorded input. Confidence
intervals come from the Jacobian at the optimum (residuals taken as white: with coloured
residuals they are optimistic, and the report says which coefficients the data cannot tell).
The depth kinematics z_dot = a_z theta (+ w) are fitted by linear least squares on the depth
rate. The fit uses the first ``fit_fraction`` of a segment; the variance accounted for (VAF)
is reported on the rest, which the fit never saw.
"""

from dataclasses import dataclass, field
import math

import numpy as np
from scipy.linalg import expm
from scipy.optimize import least_squares

from auv_depth_control.exceptions import ConfigError
from auv_depth_control.model import PlantModel

__all__ = ['Multisine', 'ExcitationInjector', 'Segment', 'Coefficient', 'FitResult',
           'actuator_response', 'fit_segment', 'reduce_heave_pitch', 'vaf']


def _positive(name, v, allow_zero=False):
    v = float(v)
    if not math.isfinite(v) or v < 0.0 or (v == 0.0 and not allow_zero):
        raise ConfigError(f'{name}: must be finite and {">=" if allow_zero else ">"} 0, '
                          f'got {v}')
    return v


@dataclass(frozen=True)
class Multisine:
    """Schroeder-phased multisine u(t) = A sum_k sin(k w0 t + phi_k) / peak, k = k_min..k_max,
    w0 = 2 pi / period, faded in and out over ``fade`` s; |u(t)| <= amplitude exactly."""

    amplitude: float = 0.05    # rad, peak stern-plane excitation
    period: float = 60.0       # s, one period of the multisine (w0 = 2 pi / period)
    k_min: int = 1
    k_max: int = 20
    periods: int = 3
    fade: float = 5.0          # s, raised-cosine fade in and out
    _grid: tuple = field(default=(), init=False, repr=False, compare=False)

    def __post_init__(self):
        _positive('ident.amplitude', self.amplitude)
        _positive('ident.period', self.period)
        _positive('ident.fade', self.fade, allow_zero=True)
        if not (isinstance(self.k_min, int) and isinstance(self.k_max, int)
                and 1 <= self.k_min <= self.k_max <= 500):
            raise ConfigError(f'ident.harmonics: need 1 <= k_min <= k_max <= 500, got '
                              f'{self.k_min}..{self.k_max}')
        if not (isinstance(self.periods, int) and 1 <= self.periods <= 100):
            raise ConfigError(f'ident.periods: must be 1..100, got {self.periods}')
        if 2.0 * self.fade >= self.duration:
            raise ConfigError(f'ident.fade: {self.fade} s leaves nothing of a '
                              f'{self.duration} s manoeuvre')
        k = np.arange(self.k_min, self.k_max + 1)
        n = len(k)
        phi = -math.pi * (k - self.k_min) * (k - self.k_min + 1) / n
        t = np.linspace(0.0, self.period, 4096, endpoint=False)
        raw = np.sin(np.outer(t, k) * self.w0 + phi).sum(axis=1)
        object.__setattr__(self, '_grid', (k, phi, float(np.max(np.abs(raw)))))

    @property
    def w0(self) -> float:
        return 2.0 * math.pi / self.period

    @property
    def duration(self) -> float:
        return self.period * self.periods

    @property
    def band(self) -> tuple[float, float]:
        """The excited band, rad/s."""
        return self.k_min * self.w0, self.k_max * self.w0

    def __call__(self, t: float) -> float:
        """The excitation at t s from the start (0 before 0 and after the end)."""
        if not (0.0 <= t <= self.duration):
            return 0.0
        k, phi, peak = self._grid
        u = float(np.sin(k * (self.w0 * t) + phi).sum()) / peak
        if self.fade > 0.0:
            edge = min(t, self.duration - t)
            if edge < self.fade:
                u *= 0.5 - 0.5 * math.cos(math.pi * edge / self.fade)
        return self.amplitude * u


@dataclass(frozen=True)
class InjectorLimits:
    depth_band: float = 3.0      # m, |depth - hold depth| beyond this aborts
    pitch_bound: float = 0.3     # rad, |pitch| beyond this aborts
    delta_limit: float = 0.4     # rad, the sum is clipped to this
    stale_after: float = 0.5     # s without a state aborts

    def __post_init__(self):
        for name in ('depth_band', 'pitch_bound', 'delta_limit', 'stale_after'):
            _positive(f'ident.{name}', getattr(self, name))


class ExcitationInjector:
    """Adds the multisine to the controller's command, with the manoeuvre's safety bounds.

    ``command(t, nominal)`` returns the stern-plane angle to send: nominal + excitation while
    the manoeuvre runs, clipped to +-delta_limit; only the nominal command once it has ended
    or aborted (the controller's hold takes over: nothing else changes). ``on_state`` feeds the
    bounds; the hold depth is the depth at the first state (or ``hold_depth``)."""

    def __init__(self, signal: Multisine, limits: InjectorLimits = InjectorLimits(),
                 start_delay: float = 20.0, hold_depth: float | None = None):
        self.signal, self.limits = signal, limits
        self.start_delay = _positive('ident.start_delay', start_delay, allow_zero=True)
        self.hold_depth = hold_depth
        self.t0: float | None = None
        self.last_state_t: float | None = None
        self.abort_reason = ''
        self.finished = False

    @property
    def active(self) -> bool:
        return not self.abort_reason and not self.finished

    def on_state(self, t: float, depth: float, pitch: float) -> None:
        if not (math.isfinite(t) and math.isfinite(depth) and math.isfinite(pitch)):
            self._abort('non-finite state')
            return
        if self.t0 is None:
            self.t0 = t
            if self.hold_depth is None:
                self.hold_depth = depth
        self.last_state_t = t
        lim = self.limits
        if abs(depth - self.hold_depth) > lim.depth_band:
            self._abort(f'depth {depth:.2f} m left the band {self.hold_depth:.2f} '
                        f'+- {lim.depth_band:g} m')
        elif abs(pitch) > lim.pitch_bound:
            self._abort(f'pitch {pitch:.3f} rad beyond +-{lim.pitch_bound:g} rad')

    def _abort(self, reason):
        if self.active:
            self.abort_reason = reason

    def excitation(self, t: float) -> float:
        if self.t0 is None or not self.active:
            return 0.0
        if self.last_state_t is None or t - self.last_state_t > self.limits.stale_after:
            self._abort(f'no state for {self.limits.stale_after:g} s')
            return 0.0
        tau = t - self.t0 - self.start_delay
        if tau > self.signal.duration:
            self.finished = True
            return 0.0
        return self.signal(tau)

    def command(self, t: float, nominal: float) -> float:
        if not math.isfinite(nominal):
            self._abort('non-finite controller command')
            return nominal
        lim = self.limits.delta_limit
        return min(lim, max(-lim, nominal + self.excitation(t)))

    @property
    def progress(self) -> float:
        """Fraction of the manoeuvre done (0..1)."""
        if self.t0 is None or self.last_state_t is None:
            return 0.0
        total = self.start_delay + self.signal.duration
        return min(1.0, max(0.0, (self.last_state_t - self.t0) / total))


# --- Data -----------------------------------------------------------------------------------

@dataclass
class Segment:
    """Uniformly sampled data of one speed point: time (s), measured depth (m), depth rate
    (m/s), pitch (rad), pitch rate (rad/s), forward speed (m/s) and the stern-plane angle the
    fin actually had (rad: measured, or the command through the stated actuator)."""

    t: np.ndarray
    depth: np.ndarray
    depth_rate: np.ndarray
    pitch: np.ndarray
    pitch_rate: np.ndarray
    delta: np.ndarray
    speed: float
    source: str = ''
    # True: ``delta`` is a held command (constant from one sample to the next, an ideal fin);
    # False: the angle of a fin that moves between samples (measured, or through a lag).
    held: bool = False

    def __post_init__(self):
        n = len(self.t)
        for name in ('depth', 'depth_rate', 'pitch', 'pitch_rate', 'delta'):
            a = np.asarray(getattr(self, name), float)
            if len(a) != n:
                raise ConfigError(f'{self.source}: {name} has {len(a)} samples, t has {n}')
            setattr(self, name, a)
        self.t = np.asarray(self.t, float)
        if n < 200:
            raise ConfigError(f'{self.source}: {n} samples: too short to identify (>= 200)')
        dt = np.diff(self.t)
        if not np.all(dt > 0):
            raise ConfigError(f'{self.source}: time stamps must increase')
        for name in ('t', 'depth', 'depth_rate', 'pitch', 'pitch_rate', 'delta'):
            if not np.all(np.isfinite(getattr(self, name))):
                raise ConfigError(f'{self.source}: {name} has non-finite samples')
        if not (math.isfinite(self.speed) and self.speed > 0.0):
            raise ConfigError(f'{self.source}: forward speed must be > 0, got {self.speed}')

    @property
    def dt(self) -> float:
        return float(np.median(np.diff(self.t)))

    def window(self, i0, i1) -> 'Segment':
        return Segment(self.t[i0:i1], self.depth[i0:i1], self.depth_rate[i0:i1],
                       self.pitch[i0:i1], self.pitch_rate[i0:i1], self.delta[i0:i1],
                       self.speed, self.source, self.held)


def actuator_response(t, command, time_constant=0.0, rate_limit=0.0, limit=0.0):
    """The fin angle at each sample time that the commands give through the stated actuator
    (limit, rate limit, lag), for data without fin feedback: the command of sample i acts
    from t[i] to t[i+1], as a zero-order hold does (the fin starts at the first command)."""
    t, command = np.asarray(t, float), np.asarray(command, float)
    out = np.empty_like(command)
    if not len(command):
        return out
    d = command[0]
    for i in range(len(command)):
        out[i] = d
        if i + 1 == len(command):
            break
        h = t[i + 1] - t[i]
        c = command[i]
        if limit > 0.0:
            c = min(limit, max(-limit, c))
        target = d + (c - d) * (1.0 - math.exp(-h / time_constant)) if time_constant > 0.0 \
            else c
        if rate_limit > 0.0:
            step = rate_limit * h
            target = min(d + step, max(d - step, target))
        d = target
    return out


# --- Model fit ------------------------------------------------------------------------------

@dataclass(frozen=True)
class Coefficient:
    name: str
    value: float
    ci95: float              # half width of the 95 % interval
    identifiable: bool       # the interval is tight enough to tell (|value| > 4 ci95 or tiny)

    @property
    def relative_ci(self) -> float:
        return self.ci95 / abs(self.value) if self.value != 0.0 else math.inf


@dataclass(frozen=True)
class FitResult:
    structure: str            # 'pitch' | 'heave_pitch'
    speed: float
    coefficients: tuple       # Coefficient, in the structure's order
    a: np.ndarray             # continuous A of the fitted states
    b: np.ndarray             # B (stern plane)
    model: PlantModel         # the structured [q, z, theta] form (heave residualized)
    vaf: dict                 # channel -> VAF % on the held-out data
    vaf_fit: dict             # channel -> VAF % on the fitted data
    noise: dict               # channel -> residual std on the held-out data
    warnings: tuple
    z_fit: dict               # depth kinematics: a_z (and a_zw), their ci95, residual std

    def coefficient(self, name) -> Coefficient:
        for c in self.coefficients:
            if c.name == name:
                return c
        raise KeyError(name)


_PITCH = ('M_q', 'M_theta', 'M_delta_s', 'c_q')
# Per row: w, q, theta, delta_s, the cross-flow drag w|w| and q|q|, a constant.
_HEAVE = ('Z_w', 'Z_q', 'Z_theta', 'Z_delta_s', 'Z_ww', 'Z_qq', 'c_w',
          'M_w', 'M_q', 'M_theta', 'M_delta_s', 'M_ww', 'M_qq', 'c_q')


def _matrices(structure, p):
    """Continuous (A, B) of the fitted states, the small-signal (linear) part; inputs of B:
    delta_s and a constant 1."""
    if structure == 'pitch':        # states [q, theta]
        m_q, m_t, m_d, c_q = p
        a = np.array([[m_q, m_t], [1.0, 0.0]])
        b = np.array([[m_d, c_q], [0.0, 0.0]])
    else:                           # states [w, q, theta]; inputs also w|w| and q|q|
        z_w, z_q, z_t, z_d, z_ww, z_qq, c_w, m_w, m_q, m_t, m_d, m_ww, m_qq, c_q = p
        a = np.array([[z_w, z_q, z_t], [m_w, m_q, m_t], [0.0, 1.0, 0.0]])
        b = np.array([[z_d, c_w, z_ww, z_qq], [m_d, c_q, m_ww, m_qq], [0.0, 0.0, 0.0, 0.0]])
    return a, b


def _discretize(a, b, dt):
    n, m = a.shape[0], b.shape[1]
    aug = np.zeros((n + m, n + m))
    aug[:n, :n], aug[:n, n:] = a, b
    e = expm(aug * dt)
    return e[:n, :n], e[:n, n:]


def vaf(y, yhat) -> float:
    """Variance accounted for, %: 100 (1 - var(y - yhat) / var(y))."""
    vy = float(np.var(y))
    return 100.0 * (1.0 - float(np.var(y - yhat)) / vy) if vy > 0.0 else math.nan


def reduce_heave_pitch(a, b, speed, a_zw=1.0, a_zt=None, inertia=8.33, name='identified'):
    """The structured [q, z, theta] model of a [w, q, theta] fit, w residualized (w_dot = 0),
    exactly as ``remus.linearize`` builds ``reduced``; z_dot = a_zw w + a_zt theta."""
    a_zt = -speed if a_zt is None else a_zt
    aww, awq, awt, bw = a[0, 0], a[0, 1], a[0, 2], b[0, 0]
    if aww >= 0.0:
        raise ConfigError(f'identified heave damping Z_w = {aww:.4g} >= 0: cannot residualize')
    a_q = a[1, 1] - a[1, 0] * awq / aww
    a_t = a[1, 2] - a[1, 0] * awt / aww
    b_d = b[1, 0] - a[1, 0] * bw / aww
    a_z = a_zt - a_zw * awt / aww
    return PlantModel(a_q=float(a_q), a_theta=float(a_t), b_delta=float(b_d), a_z=float(a_z),
                      inertia=inertia, name=name)


def _ls_line(x, y):
    """Least squares y = x @ beta; returns (beta, ci95, residual std)."""
    beta, *_ = np.linalg.lstsq(x, y, rcond=None)
    r = y - x @ beta
    dof = max(1, len(y) - x.shape[1])
    s2 = float(r @ r) / dof
    cov = s2 * np.linalg.pinv(x.T @ x)
    return beta, 1.96 * np.sqrt(np.maximum(np.diag(cov), 0.0)), math.sqrt(s2)


def _shoot(ad, bd, x_start, u_win):
    """Simulate every window from its own initial state: x_start (W, n), u_win (W, H, m);
    returns (W, H, n), the state at each of the H samples (the first is x_start)."""
    w_n, h_n, _ = u_win.shape
    out = np.empty((w_n, h_n, x_start.shape[1]))
    x = x_start
    adt, bdt = ad.T, bd.T
    for k in range(h_n):
        out[:, k] = x
        x = x @ adt + u_win[:, k] @ bdt
    return out


def _windows(n0, n1, h_n):
    starts = np.arange(n0, n1 - h_n + 1, h_n)
    return starts[:, None] + np.arange(h_n)[None, :]


def fit_segment(seg: Segment, structure: str = 'auto', fit_fraction: float = 0.7,
                inertia: float = 8.33, min_relative_ci: float = 0.1,
                horizon: float = 2.0) -> FitResult:
    """Fit the depth plane at one speed point (see the module docstring).

    Equation error first (linear least squares of the pitch (and heave) acceleration, from
    Savitzky-Golay derivatives, on the measured states and fin angle), then output error over
    windows of ``horizon`` s, each started from the measured state (multiple shooting: the
    REMUS 100 is open-loop unstable in pitch-heave at every speed, so a free-run simulation
    of the whole record would diverge). The held-out VAF is that of the same
    ``horizon``-ahead simulation on the part the fit never saw.

    ``structure`` 'auto' fits ``pitch`` and keeps ``heave_pitch`` when the heave channel
    shows dynamics (w = z_dot + U sin(theta) moves) and the coupled form explains the pitch
    clearly better on the held-out data."""
    if structure not in ('auto', 'pitch', 'heave_pitch'):
        raise ConfigError(f'structure: expected auto, pitch or heave_pitch, got {structure!r}')
    if not 0.3 <= fit_fraction <= 0.9:
        raise ConfigError(f'fit_fraction: must be in [0.3, 0.9], got {fit_fraction}')
    if not (math.isfinite(horizon) and 0.2 <= horizon <= 60.0):
        raise ConfigError(f'horizon: must be in [0.2, 60] s, got {horizon}')
    if structure == 'auto':
        pitch = fit_segment(seg, 'pitch', fit_fraction, inertia, min_relative_ci, horizon)
        w = seg.depth_rate + seg.speed * np.sin(seg.pitch)
        if np.std(w) < 0.05 * seg.speed * np.std(seg.pitch):
            return pitch    # no heave dynamics in the data: z_dot = -U theta explains it
        try:
            heave = fit_segment(seg, 'heave_pitch', fit_fraction, inertia, min_relative_ci,
                                horizon)
        except ConfigError:
            return pitch    # the heave channel is noise (no stable heave mode in it)
        if heave.vaf['heave_w'] > 50.0 and (heave.vaf['pitch'] - pitch.vaf['pitch'] > 1.0
                                            or pitch.vaf['pitch'] < 90.0):
            return heave
        # A pitch fit with negative pitch damping (M_q > 0) where the coupled fit finds it
        # positive: the pitch-only form has folded the heave's Munk moment into M_q and
        # M_theta (a weak-fin vehicle held well at 1.0 m/s: M_q +0.17 and M_theta -0.157
        # against -0.21 and -0.468, at a held-out pitch VAF of 99.7 % all the same).
        if (heave.vaf['heave_w'] > 50.0 and pitch.coefficient('M_q').value > 0.0
                and heave.coefficient('M_q').value < 0.0):
            return heave
        return pitch
    from scipy.signal import savgol_filter
    dt = seg.dt
    n = len(seg.t)
    n_fit = int(n * fit_fraction)
    h_n = max(5, int(round(horizon / dt)))
    if n_fit < 3 * h_n or n - n_fit < 2 * h_n:
        raise ConfigError(f'{seg.source}: {n * dt:.0f} s of data is too short for windows of '
                          f'{horizon:g} s')
    th, q = seg.pitch, seg.pitch_rate
    d = seg.delta
    # A moving fin sampled at the start of each interval: the interval's mean (trapezoid) is
    # the zero-order-hold input that matches it; a held command is that input already.
    d_hold = d if seg.held else np.append(0.5 * (d[:-1] + d[1:]), d[-1])
    w = seg.depth_rate + seg.speed * np.sin(th)   # heave velocity (body z, small angles)
    heave = structure == 'heave_pitch'
    x = np.column_stack([w, q, th] if heave else [q, th])
    names = _HEAVE if heave else _PITCH
    npar = len(names)
    # 1. Equation error: smoothed states and their derivatives (window ~0.3 s, quadratic).
    win = max(5, int(round(0.3 / dt)) | 1)
    xs = savgol_filter(x, win, 2, axis=0)
    xd = savgol_filter(x, win, 2, deriv=1, delta=dt, axis=0)
    ds = savgol_filter(d, win, 2)
    if heave:   # [w, q, theta, delta, w|w|, q|q|, 1]
        reg = np.column_stack([xs, ds, xs[:, 0] * np.abs(xs[:, 0]),
                               xs[:, 1] * np.abs(xs[:, 1]), np.ones(n)])[:n_fit]
    else:       # [q, theta, delta, 1]
        reg = np.column_stack([xs, ds, np.ones(n)])[:n_fit]
    p_ee = []
    for r in ([0, 1] if heave else [0]):
        beta, *_ = np.linalg.lstsq(reg, xd[:n_fit, r], rcond=None)
        p_ee.extend(beta)
    p_ee = np.array(p_ee)
    u_in = np.column_stack([d_hold, np.ones(n)])
    if heave:
        # The cross-flow drag enters as inputs computed from the measured (smoothed) states:
        # over a window of a few seconds they stay close to the model's, and the windows'
        # simulation stays linear (exact zero-order-hold matrices, fast).
        u_in = np.column_stack([u_in, xs[:, 0] * np.abs(xs[:, 0]),
                                xs[:, 1] * np.abs(xs[:, 1])])
    scale = np.array([max(float(np.std(x[:n_fit, i])), 1e-9) for i in range(x.shape[1])])
    idx_fit = _windows(0, n_fit, h_n)
    idx_val = _windows(n_fit, n, h_n)

    def predict(p, idx):
        a, b = _matrices(structure, p)
        ad, bd = _discretize(a, b, dt)
        return _shoot(ad, bd, x[idx[:, 0]], u_in[idx])

    def residual(p):
        with np.errstate(all='ignore'):
            xp = predict(p, idx_fit)
        r = ((xp - x[idx_fit]) / scale).reshape(-1)
        return np.where(np.isfinite(r), r, 1e3)

    # 2. Output error over the windows, from the equation-error estimate.
    start = p_ee if np.all(np.isfinite(p_ee)) else np.zeros(npar)
    try:
        fit = least_squares(residual, start, method='trf', x_scale='jac', max_nfev=100)
    except (ValueError, np.linalg.LinAlgError) as e:
        raise ConfigError(f'{seg.source}: the fit failed: {e}') from None
    p = fit.x
    jac = fit.jac
    dof = max(1, jac.shape[0] - npar)
    s2 = 2.0 * fit.cost / dof
    cov = s2 * np.linalg.pinv(jac.T @ jac)
    # Residuals of one window are correlated (a model error grows along it): the effective
    # number of samples is about one per window per channel times the horizon's independent
    # stretches; widen by the lag-1 autocorrelation (N_eff = N (1 - rho) / (1 + rho)).
    res = residual(p).reshape(-1, x.shape[1])
    rho = float(np.clip(np.nanmean([np.corrcoef(res[1:, i], res[:-1, i])[0, 1]
                                    for i in range(res.shape[1])]), 0.0, 0.995))
    inflate = math.sqrt((1.0 + rho) / (1.0 - rho))
    ci = 1.96 * np.sqrt(np.maximum(np.diag(cov), 0.0)) * inflate
    a, b = _matrices(structure, p)
    warnings = []
    coefs = []
    for name, v, c in zip(names, p, ci):
        minor = name.startswith('c_') or name in ('Z_q', 'Z_theta', 'Z_delta_s', 'Z_ww',
                                                  'Z_qq', 'M_ww', 'M_qq')
        ident = bool(c <= min_relative_ci * abs(v))
        coefs.append(Coefficient(name, float(v), float(c), ident))
        if not ident and not minor:
            warnings.append(f'{name} = {v:.4g} +- {c:.2g}: the data cannot tell it within '
                            f'{100 * min_relative_ci:.0f} % (more amplitude, longer or a '
                            f'wider band)')
    chans = ('heave_w', 'pitch_rate', 'pitch') if heave else ('pitch_rate', 'pitch')
    with np.errstate(all='ignore'):
        pv, pf = predict(p, idx_val), predict(p, idx_fit)
    vaf_v, vaf_f, noise = {}, {}, {}
    for i, ch in enumerate(chans):
        yv, yf = x[idx_val][..., i], x[idx_fit][..., i]
        vaf_v[ch] = vaf(yv.ravel(), pv[..., i].ravel())
        vaf_f[ch] = vaf(yf.ravel(), pf[..., i].ravel())
        noise[ch] = float(np.std(np.diff(x[n_fit:, i])) / math.sqrt(2.0))
    if not vaf_v['pitch'] >= 80.0:
        warnings.append(f'held-out pitch VAF {vaf_v["pitch"]:.1f} % ({horizon:g} s ahead): '
                        'the model does not explain the data (nonlinear, coupled, or too '
                        'little excitation)')
    # Depth kinematics on the measured depth rate: z_dot = a_z theta + c (+ a_zw w).
    if heave:
        xz = np.column_stack([th, w, np.ones(n)])
        beta, zci, zs = _ls_line(xz, seg.depth_rate)
        z_fit = {'a_z': float(beta[0]), 'a_z_ci95': float(zci[0]), 'a_zw': float(beta[1]),
                 'a_zw_ci95': float(zci[1]), 'residual_std': zs}
        model = reduce_heave_pitch(a, b, seg.speed, a_zw=z_fit['a_zw'], a_zt=z_fit['a_z'],
                                   inertia=inertia, name=f'identified@{seg.speed:g}')
    else:
        xz = np.column_stack([th, np.ones(n)])
        beta, zci, zs = _ls_line(xz, seg.depth_rate)
        z_fit = {'a_z': float(beta[0]), 'a_z_ci95': float(zci[0]), 'residual_std': zs}
        model = PlantModel(a_q=float(p[0]), a_theta=float(p[1]), b_delta=float(p[2]),
                           a_z=float(beta[0]), inertia=inertia,
                           name=f'identified@{seg.speed:g}')
        if abs(z_fit['a_z'] + seg.speed) > 0.2 * seg.speed:
            warnings.append(f'depth kinematics a_z = {z_fit["a_z"]:.3g}, expected about -U '
                            f'= {-seg.speed:.3g}: heave couples in (try --structure '
                            'heave_pitch), or check the speed and depth-rate signals')
    noise['depth'] = float(np.std(np.diff(seg.depth, 2)) / math.sqrt(6.0))
    return FitResult(structure=structure, speed=seg.speed, coefficients=tuple(coefs), a=a,
                     b=b[:, :1], model=model, vaf=vaf_v, vaf_fit=vaf_f, noise=noise,
                     warnings=tuple(warnings), z_fit=z_fit)
