"""Loop design with margins: frequency responses of both loops including the stern plane's
first-order lag, the sample-and-hold delay and the rate limit, margins of any configuration
(Ziegler-Nichols included), and a numeric design of both loops for stated margins.

Loops (the sign inversions of the plant and of delta_s = -u cancel, see dual_loop):

    inner  L_i(s) = C_i(s) A(s) e^{-s T_d} (-G(s)),  G = theta/delta_s,  A = 1/(tau s + 1)
    outer  L_o(s) = C_o(s) T_i(s) U / s,             T_i = L_i / (1 + L_i) (theta/theta_ref)

T_d = dt / 2 is the zero-order hold's delay (the command is computed from the sample at t_k and
held over the period). The outer controller C_o is the outer PID, or the fuzzy map's small-signal
gains (slopes at the origin) times the lead; with the observer the change of error is the
estimated depth rate, taken as ideal (its lag is far above the outer crossover).

Rate limit: a rate limiter driven by a sinusoid of amplitude A at w has a describing function
that depends on x = A w / R only; its phase lag, turned into an equivalent delay at the inner
crossover, is ``rate_limit_delay``. ``margins`` reports the delta_s amplitude at the inner
crossover at which that lag eats the whole phase margin (a limit cycle can start there).

Design (``design``): the inner PID and the outer PD(+I) maximize the integral gain (Astrom and
Hagglund's MIGO: the integrated error after a load disturbance is 1/ki) under a bound on the
maximum sensitivity Ms and lower bounds on the phase and gain margins, on EVERY plant of the
robustness set (M_q, M_theta, M_delta_s, U x 0.7 and x 1.3, one at a time and all together),
with the actuator lag, the hold's delay and an equivalent delay for the rate limit; the inner
controller's high-frequency gain is bounded too (noise). scipy's differential evolution, fixed
seed: deterministic.

    loop_design [--tau 0.1] [--rate-limit 0.5] [--rate 50] [--design [--preset table1]]
                [--out docs/margins.md]
"""

from dataclasses import dataclass, replace
import math
import sys

import numpy as np
from scipy.optimize import differential_evolution

from auv_depth_control import cli
from auv_depth_control.model import model_from_preset, PRESETS
from auv_depth_control.pid import PidGains

__all__ = ['Margins', 'LoopMargins', 'margins', 'loop_margins', 'config_margins',
           'rate_limiter_df', 'design', 'DesignResult', 'robust_models', 'SHIPPED',
           'shipped_config', 'main', 'PitchPlant', 'InnerMargins', 'inner_margins',
           'design_inner', 'ScheduleDesign', 'design_schedule', 'schedule_gains',
           'SCHEDULE_SPEEDS', 'SCHEDULE_TARGETS', 'remus_pitch_plants', 'scaled_schedule',
           'config_schedule', 'speed_point_lines']

W = np.logspace(-3, 2.5, 6000)


@dataclass(frozen=True)
class Margins:
    phase_margin_deg: float   # at the (last) gain crossover; nan if |L| never crosses 1
    gain_margin_db: float     # at the first phase crossover above crossover; inf if none
    delay_margin_s: float     # PM / w_c
    crossover: float          # rad/s
    ms: float                 # max |1 / (1 + L)|


def margins(loop, w=W):
    """Margins of the open loop ``loop`` (complex array on the grid ``w``)."""
    mag = np.abs(loop)
    ph = np.unwrap(np.angle(loop))
    # Reference the phase so that it starts in (-2 pi, 0] (loops with integrators: -90..-180).
    ph -= 2 * np.pi * np.ceil(ph[0] / (2 * np.pi))
    ms = float(np.max(1.0 / np.abs(1.0 + loop)))
    above = mag >= 1.0
    idx = np.nonzero(above[:-1] & ~above[1:])[0]
    if len(idx) == 0:
        return Margins(math.nan, math.inf, math.nan, math.nan, ms)
    i = idx[-1]
    f = (0.0 - math.log(mag[i])) / (math.log(mag[i + 1]) - math.log(mag[i]))
    wc = float(math.exp(math.log(w[i]) + f * (math.log(w[i + 1]) - math.log(w[i]))))
    phc = float(ph[i] + f * (ph[i + 1] - ph[i]))
    pm = math.degrees(phc + math.pi)
    pm = (pm + 180.0) % 360.0 - 180.0
    # Phase crossovers (-180 deg + k 360) with gain: the smallest 1/|L| above 1 crossing.
    gm = math.inf
    k = np.floor((ph + np.pi) / (2 * np.pi))
    cross = np.nonzero(np.diff(k) != 0)[0]
    for j in cross:
        g = 1.0 / max(mag[j], mag[j + 1])
        if mag[j] < 1.0 and w[j] > wc * 0.999:
            gm = min(gm, g)
    dm = math.radians(pm) / wc if pm > 0 else 0.0
    return Margins(pm, 20.0 * math.log10(gm) if math.isfinite(gm) else math.inf, dm, wc, ms)


def _pid(g, s):
    c = g.kp + g.ki / s
    if g.kd > 0.0:
        c = c + g.kd * s / (g.derivative_filter * s + 1.0)
    return c


def inner_loop(model, gains, tau=0.0, dt=0.02, extra_delay=0.0, w=W):
    s = 1j * w
    a_q, a_theta, b, _ = model.coefficients
    g = b / (s * s - a_q * s - a_theta)
    act = 1.0 / (tau * s + 1.0)
    return _pid(gains, s) * act * np.exp(-s * (0.5 * dt + extra_delay)) * (-g)


def outer_controller(config, w=W):
    """Small-signal outer controller C_o(jw) of a DualLoopConfig (rad of pitch per m)."""
    s = 1j * w
    c = config
    if c.mode == 'pid':
        if c.observer.enabled:
            g = c.outer_pid
            return g.kp + g.ki / s + g.kd * s
        return _pid(c.outer_pid, s)
    ke, kde = fuzzy_slopes(config)
    de_path = s / (c.de_filter * s + 1.0) if not c.observer.enabled else s
    out = c.u_gain * (ke * c.e_gain + kde * c.de_gain * de_path)
    if c.mode == 'fuzzy_lead':
        ld = c.lead
        out = out * ld.gain * (ld.time_constant * s + 1.0) / (ld.alpha * ld.time_constant * s
                                                                 + 1.0)
    if c.fuzzy_integral_gain > 0.0:
        out = out + c.fuzzy_integral_gain / s
    return out


def fuzzy_slopes(config, h=0.05):
    """Slopes of the fuzzy map at the origin, per unit of its (scaled) inputs: central
    differences over +-h of each universe's half width (the map is piecewise smooth)."""
    f = config.fuzzy_engine
    u1 = f.input1.universe[1] * h
    u2 = f.input2.universe[1] * h
    return (f(u1, 0.0) - f(-u1, 0.0)) / (2 * u1), (f(0.0, u2) - f(0.0, -u2)) / (2 * u2)


def outer_loop(config, model, inner_gains=None, tau=0.0, dt=0.02, extra_delay=0.0, w=W,
               speed_ratio=1.0):
    """L_o(jw); ``speed_ratio`` = U_scheduled / U_true (1 with speed scheduling, else the
    ratio of the fallback to the true speed scales the loop gain)."""
    li = inner_loop(model, inner_gains or config.inner_pid, tau, dt, extra_delay, w)
    ti = li / (1.0 + li)
    u = -model.coefficients[3]
    return outer_controller(config, w) * ti * u / (1j * w) / speed_ratio


def rate_limiter_df(x, n=4096):
    """Describing function (complex gain of the fundamental) of a rate limiter for a sinusoid
    whose peak rate is x times the limit (x <= 1: 1, linear)."""
    if x <= 1.0:
        return 1.0 + 0j
    t = np.linspace(0.0, 2 * np.pi * 6, 6 * n, endpoint=False)
    u = np.sin(t)
    step = (2 * np.pi / n) / x     # the limit on du per sample, for a unit-amplitude input
    y = np.empty_like(u)
    prev = 0.0
    for k in range(len(u)):
        prev = min(max(u[k], prev - step), prev + step)
        y[k] = prev
    tt, yy = t[-n:], y[-n:]
    b1 = 2.0 * np.mean(yy * np.sin(tt))
    a1 = 2.0 * np.mean(yy * np.cos(tt))
    return complex(b1, a1)


@dataclass(frozen=True)
class LoopMargins:
    inner: Margins
    outer: Margins
    rate_limit_amplitude: float   # rad: delta_s amplitude at inner crossover that eats the PM


def loop_margins(config, model, tau=0.0, dt=0.02, rate_limit=0.0, speed_ratio=1.0):
    """Margins of both loops of a DualLoopConfig on ``model`` with the actuator lag ``tau``."""
    mi = margins(inner_loop(model, config.inner_pid, tau, dt))
    mo = margins(outer_loop(config, model, tau=tau, dt=dt, speed_ratio=speed_ratio))
    amp = math.nan
    if rate_limit > 0.0 and math.isfinite(mi.phase_margin_deg) and mi.phase_margin_deg > 0:
        # Smallest x whose describing-function phase lag equals the phase margin.
        for x in np.linspace(1.0, 20.0, 400):
            if -math.degrees(np.angle(rate_limiter_df(x, 512))) >= mi.phase_margin_deg:
                amp = x * rate_limit / mi.crossover
                break
        else:
            amp = math.inf
    return LoopMargins(mi, mo, amp)


config_margins = loop_margins


def robust_models(model):
    """The robustness set: nominal, each of M_q, M_theta, M_delta_s, U x 0.7 and x 1.3, and
    all together."""
    out = [model]
    for k in ('m_q', 'm_theta', 'm_delta_s', 'u'):
        for f in (0.7, 1.3):
            out.append(model.scaled(**{k: f}))
    for f in (0.7, 1.3):
        out.append(model.scaled(m_q=f, m_theta=f, m_delta_s=f, u=f))
    return out


@dataclass(frozen=True)
class DesignResult:
    inner: PidGains
    outer: PidGains
    worst_inner: Margins
    worst_outer: Margins


def _worst(ms):
    return Margins(min(m.phase_margin_deg for m in ms), min(m.gain_margin_db for m in ms),
                   min(m.delay_margin_s for m in ms), min(m.crossover for m in ms),
                   max(m.ms for m in ms))


def _ok(m, pm, gm, ms_max):
    return (math.isfinite(m.phase_margin_deg) and m.phase_margin_deg >= pm
            and m.gain_margin_db >= gm and m.ms <= ms_max)


def design(model, tau=0.1, dt=0.02, rate_limit=0.5, inner_pm=50.0, inner_gm=8.0,
           inner_ms=1.6, outer_pm=50.0, outer_gm=8.0, outer_ms=1.6, max_hf_gain=30.0,
           tf=0.05, outer_ki=True, speed_scheduled=True, seed=1, maxiter=60):
    """Inner PID and outer PD(+I) maximizing ki under the margins on the robustness set.

    The rate limit enters as an equivalent delay: at the rate limiter's onset (x = 2) its
    phase lag at the inner crossover, for a crossover of about 1.5 rad/s. Outer loop: with
    speed scheduling the U variations of the set are divided out (speed_ratio 1).
    """
    models = robust_models(model)
    lag = -np.angle(rate_limiter_df(2.0, 512)) / 1.5 if rate_limit > 0.0 else 0.0

    def inner_cost(p):
        kp, ki, kd = p
        g = PidGains(kp=kp, ki=ki, kd=kd, derivative_filter=tf)
        if kd / tf + kp > max_hf_gain:
            return 1e3 + kd / tf
        pen = 0.0
        for m in models:
            mm = margins(inner_loop(m, g, tau, dt, lag))
            if not _ok(mm, inner_pm, inner_gm, inner_ms):
                pm = mm.phase_margin_deg if math.isfinite(mm.phase_margin_deg) else -90
                pen += max(0.0, inner_pm - pm) + 10 * max(0.0, inner_gm - mm.gain_margin_db) \
                    + 100 * max(0.0, mm.ms - inner_ms)
        return 100.0 + pen if pen > 0 else -ki

    r = differential_evolution(inner_cost, [(0.1, 10.0), (0.0, 10.0), (0.0, 3.0)], seed=seed,
                               maxiter=maxiter, popsize=12, tol=1e-6, polish=False)
    kp, ki, kd = r.x
    inner = PidGains(kp=float(kp), ki=float(ki), kd=float(kd), derivative_filter=tf,
                     name='inner_pid')

    from auv_depth_control.parameters.controller import paper_controller_config
    # The paper's pid configuration (no reference model, no feed-forward, no rate limit) with
    # the observer on: the outer loop is designed on the estimates.
    base = paper_controller_config(mode='pid')

    def outer_cfg(p):
        okp, oki, okd = p
        return base.with_changes(inner_pid=inner, observer=replace(base.observer, enabled=True),
                                 outer_pid=PidGains(kp=okp, ki=oki if outer_ki else 0.0, kd=okd,
                                                    name='outer_pid'))

    def outer_cost(p):
        cfg = outer_cfg(p)
        pen = 0.0
        for m in models:
            ratio = 1.0 if speed_scheduled else model.coefficients[3] / m.coefficients[3]
            mm = margins(outer_loop(cfg, m, tau=tau, dt=dt, extra_delay=lag,
                                    speed_ratio=ratio))
            if not _ok(mm, outer_pm, outer_gm, outer_ms):
                pm = mm.phase_margin_deg if math.isfinite(mm.phase_margin_deg) else -90
                pen += max(0.0, outer_pm - pm) + 10 * max(0.0, outer_gm - mm.gain_margin_db) \
                    + 100 * max(0.0, mm.ms - outer_ms)
        if pen > 0:
            return 100.0 + pen
        return -(p[1] if outer_ki else p[0])

    r = differential_evolution(outer_cost, [(0.01, 1.0), (0.0, 0.3), (0.0, 2.0)], seed=seed,
                               maxiter=maxiter, popsize=12, tol=1e-6, polish=False)
    okp, oki, okd = r.x
    outer = PidGains(kp=float(okp), ki=float(oki) if outer_ki else 0.0, kd=float(okd),
                     name='outer_pid')
    cfg = outer_cfg(r.x)
    wi = _worst([margins(inner_loop(m, inner, tau, dt, lag)) for m in models])
    wo = _worst([margins(outer_loop(cfg, m, tau=tau, dt=dt, extra_delay=lag)) for m in models])
    return DesignResult(inner, outer, wi, wo)


# -- the inner loop scheduled over speed (issue 17) ------------------------------------------
#
# The vehicle's pitch dynamics change with U: the fin moment grows with U^2 (16x from 0.8 to
# 3.2 m/s) and on the REMUS the Munk moment makes the heave-pitch plant open-loop unstable. The
# inner PID is designed at each speed point on the full linearization (heave included), for
# margins stated on the loop with everything between the command and the fin's effect:
#
#     L(s) = C(s) A(s) e^{-s (dt/2 + latency)} N_rl (-G_U(s))
#
# A = 1 / (tau s + 1) the fin's lag, dt/2 the hold, ``latency`` a budget of transport delay
# (servo plus bus), N_rl the rate limiter's describing function at ``rate_x`` times its onset
# (a complex gain: |N| < 1 and a phase lag). Margins on a loop whose plant is unstable or has
# several crossovers: every gain crossover counts (PM the smallest, the delay margin the
# smallest PM_i / w_i), every phase crossover counts both ways (GM the smallest |gain change|
# in dB that destabilizes, up or down), and the nominal closed loop must be stable (Nyquist:
# the encirclements of -1 on a contour just right of the imaginary axis equal the open-loop
# unstable poles).

SCHEDULE_SPEEDS = (0.8, 1.0, 1.5, 2.0, 2.5)   # m/s, the REMUS 100 design points
# The unscheduled vehicle inner PID (kp, ki, kd) and the REMUS speed it suits best: the seed.
FIXED_GAINS, FIXED_GAINS_SPEED = (1.806, 1.736, 2.002), 1.5
# Stated margins of every design point (issue 17): PM, |GM|, delay margin beyond the lag, the
# hold and the latency budget; the budget; the rate limiter's DF amplitude; the noise bound.
SCHEDULE_TARGETS = dict(pm=45.0, gm=8.0, dm=0.15, latency=0.08, rate_x=1.5, max_hf_gain=60.0)


@dataclass(frozen=True)
class PitchPlant:
    """theta/delta_s as a state-space model (a, b, c): the pitch row of any vehicle model."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    name: str = 'plant'
    speed: float = math.nan

    @classmethod
    def from_model(cls, model):
        """The structured PlantModel's pitch part (states q, theta)."""
        a_q, a_theta, b, a_z = model.coefficients
        return cls(np.array([[a_q, a_theta], [1.0, 0.0]]), np.array([b, 0.0]),
                   np.array([0.0, 1.0]), model.name, -a_z)

    def response(self, s):
        """G(s) on an array of complex s (modal form: sum of residues / (s - pole))."""
        lam, v = np.linalg.eig(self.a)
        res = (self.c @ v) * np.linalg.solve(v, self.b)
        s = np.asarray(s, complex)
        return np.sum(res[None, :] / (s[:, None] - lam[None, :]), axis=1)

    def unstable_poles(self, eps=0.0):
        return int(np.sum(np.linalg.eigvals(self.a).real > eps))


# Vehicle models that live elsewhere register a pitch-plant family under this entry-point
# group (auv_plant_sim registers 'remus100'): the controller package imports no simulator.
VEHICLE_MODELS = 'auv_depth_control.vehicle_models'


def remus_pitch_plants(speeds=SCHEDULE_SPEEDS, form='pitch_only'):
    """The REMUS 100's pitch plants at ``speeds`` (``pitch_only``: heave frozen, the form of
    the paper's Table 1, what the schedule is designed on; ``full``: heave-pitch states w, q,
    theta, open-loop unstable at speed from the Munk moment; a check), from the vehicle model
    registered as ``remus100`` in the ``VEHICLE_MODELS`` entry-point group (auv_plant_sim's
    ``remus.pitch_plants``). ImportError when no installed package provides it (a
    vehicle-only install)."""
    from importlib.metadata import entry_points
    found = [e for e in entry_points(group=VEHICLE_MODELS) if e.name == 'remus100']
    if not found:
        raise ImportError(f'no {VEHICLE_MODELS} entry point named remus100 '
                          '(auv_plant_sim provides it)')
    return found[0].load()(speeds, form)


@dataclass(frozen=True)
class InnerMargins:
    stable: bool
    phase_margin_deg: float   # smallest over the gain crossovers
    gain_margin_db: float     # smallest |gain change| (up or down) that destabilizes, dB
    gain_margin_down: bool    # that smallest one is a gain reduction (unstable plant)
    delay_margin_s: float     # smallest PM_i / w_i: extra delay the loop tolerates
    crossover: float          # highest gain crossover, rad/s
    ms: float


_WS = np.logspace(-3, 3, 4000)
_EPS = 1e-3   # s-plane shift of the Nyquist contour (integrators count as stable)


def _inner_loop_at(plant, gains, s, tau, delay, n_rl=1.0):
    act = 1.0 / (tau * s + 1.0) if tau > 0.0 else 1.0
    return _pid(gains, s) * act * np.exp(-s * delay) * n_rl * (-plant.response(s))


def inner_margins(plant, gains, tau=0.1, dt=0.02, latency=0.0, rate_x=1.0, w=_WS):
    """Margins of the inner loop L(s) above (every crossover) and its nominal stability."""
    delay = 0.5 * dt + latency
    n_rl = rate_limiter_df(rate_x, 512) if rate_x > 1.0 else 1.0
    # Nyquist on s = eps + j w, w from 0 to the top (the negative half is the conjugate), on
    # the linear loop (the DF, a complex gain of the positive frequencies only, enters the
    # margins, not this count).
    wn = np.concatenate([[0.0], np.logspace(-6, 3.5, 6000)])
    ln = _inner_loop_at(plant, gains, _EPS + 1j * wn, tau, delay)
    arg = np.unwrap(np.angle(1.0 + ln))
    ccw = 2.0 * (arg[-1] - arg[0]) / (2.0 * math.pi)
    stable = bool(plant.unstable_poles(_EPS) == round(ccw) and abs(ccw - round(ccw)) < 0.1)
    loop = _inner_loop_at(plant, gains, 1j * w, tau, delay, n_rl)
    mag, ph = np.abs(loop), np.unwrap(np.angle(loop))
    ms = float(np.max(1.0 / np.abs(1.0 + loop)))
    lm = np.log(mag)
    pms, dms, wcs = [], [], []
    for i in np.nonzero(np.sign(lm[:-1]) != np.sign(lm[1:]))[0]:
        f = -lm[i] / (lm[i + 1] - lm[i])
        wc = math.exp(math.log(w[i]) + f * (math.log(w[i + 1]) - math.log(w[i])))
        phc = ph[i] + f * (ph[i + 1] - ph[i])
        # The phase that takes this crossover to -180 deg, either way (PM), and the delay
        # that rotates it there (delay only lags: the way down, modulo a turn).
        lag_to = (math.degrees(phc) + 180.0) % 360.0
        pms.append(min(lag_to, 360.0 - lag_to))
        dms.append(math.radians(lag_to) / wc)
        wcs.append(wc)
    k = np.floor((ph + np.pi) / (2 * np.pi))
    gms = []
    for j in np.nonzero(np.diff(k) != 0)[0]:
        g = math.sqrt(mag[j] * mag[j + 1])
        gms.append(-20.0 * math.log10(g))
    if gains.ki == 0.0:
        # Without an integrator the loop is finite at DC: a negative real L(0) (an unstable
        # plant held by gain) is a phase crossover at w = 0.
        l0 = _inner_loop_at(plant, gains, np.array([1e-9j]), tau, delay)[0]
        if l0.real < 0.0 and abs(l0.imag) <= 1e-6 * abs(l0):
            gms.append(-20.0 * math.log10(abs(l0) * abs(n_rl)))
    if not pms:
        return InnerMargins(stable, math.nan, math.inf, False, math.nan, math.nan, ms)
    gm = min(gms, key=abs) if gms else math.inf
    return InnerMargins(stable, min(pms), abs(gm), bool(gms) and gm < 0.0, min(dms),
                        max(wcs), ms)


def _score(m, t):
    """The worst of PM, GM and DM over their targets (>= 1: all met), and of the maximum
    sensitivity Ms under its bound where the targets give one (``ms``)."""
    worst = min(m.phase_margin_deg / t['pm'], m.gain_margin_db / t['gm'],
                m.delay_margin_s / t['dm'])
    return min(worst, t['ms'] / m.ms) if t.get('ms') else worst


def design_inner(plant, tau=0.1, dt=0.02, tf=0.05, targets=None, seed=1, maxiter=40,
                 bounds=((0.05, 10.0), (0.02, 10.0), (0.0, 4.0)), x0=None, also_stable=None):
    """Inner PID (kp, ki, kd; derivative filter ``tf``) on ``plant`` maximizing ki (MIGO: the
    integrated error after a load disturbance is 1 / ki) under the stated margins (``targets``,
    default SCHEDULE_TARGETS) with the lag, the hold, the latency budget and the rate limiter's
    DF, and the high-frequency gain kp + kd / tf <= max_hf_gain (noise); with
    ``also_stable`` (a PitchPlant, e.g. the full heave-pitch model) the closed inner loop must
    be stable on it too (lag and hold, no latency). Differential evolution with a fixed seed:
    deterministic. Returns (PidGains, InnerMargins)."""
    t = dict(SCHEDULE_TARGETS, **(targets or {}))

    def cost(p):
        kp, ki, kd = p
        if kp + kd / tf > t['max_hf_gain']:
            return 1e3 + kp + kd / tf
        g = PidGains(kp=kp, ki=ki, kd=kd, derivative_filter=tf)
        m = inner_margins(plant, g, tau, dt, t['latency'], t['rate_x'], w=W[::6])
        if not m.stable or not math.isfinite(m.phase_margin_deg):
            return 500.0
        if also_stable is not None and not inner_margins(also_stable, g, tau, dt,
                                                         w=W[::6]).stable:
            return 400.0
        score = _score(m, t)
        # Below the targets: the best worst-normalized margin (so that a point where they
        # cannot all be met still gets the most robust design); at them: the largest ki.
        return 100.0 * (1.0 - score) + 1.0 if score < 1.0 else -ki

    if x0 is not None:
        x0 = [min(max(v, lo), hi) for v, (lo, hi) in zip(x0, bounds)]
    r = differential_evolution(cost, list(bounds), seed=seed, maxiter=maxiter, popsize=10,
                               tol=1e-6, polish=False, x0=x0)
    kp, ki, kd = (float(v) for v in r.x)
    g = PidGains(kp=kp, ki=ki, kd=kd, derivative_filter=tf, name='inner_pid')
    return g, inner_margins(plant, g, tau, dt, t['latency'], t['rate_x'])


@dataclass(frozen=True)
class ScheduleDesign:
    speeds: tuple
    gains: tuple      # PidGains per speed
    margins: tuple    # InnerMargins per speed (with the latency budget and the DF)
    plants: tuple


def design_schedule(plants, tau=0.1, dt=0.02, tf=0.05, targets=None, seed=1, maxiter=40,
                    also_stable=None):
    """``design_inner`` at each plant (sorted by its speed): the table of
    ``inner_pid.schedule.*``. ``also_stable``: {speed: PitchPlant} checked for stability."""
    plants = sorted(plants, key=lambda p: p.speed)
    also_stable = also_stable or {}
    res = []
    for p in plants:
        # Start from the vehicle's unscheduled gains scaled by the fin's moment ~ U^2 (the
        # stable region of an open-loop unstable plant is narrow; a seed inside it helps).
        x0 = [g * (FIXED_GAINS_SPEED / p.speed) ** 2 for g in FIXED_GAINS]
        res.append(design_inner(p, tau, dt, tf, targets, seed, maxiter, x0=x0,
                                also_stable=also_stable.get(p.speed)))
    return ScheduleDesign(tuple(p.speed for p in plants), tuple(g for g, _ in res),
                          tuple(m for _, m in res), tuple(plants))


def schedule_gains(speeds, kp, ki, kd, u, derivative_filter=0.05):
    """The scheduled inner PID at speed ``u``: linear interpolation of the table over U,
    clamped at its ends (the dual loop's rule)."""
    return PidGains(kp=float(np.interp(u, speeds, kp)), ki=float(np.interp(u, speeds, ki)),
                    kd=float(np.interp(u, speeds, kd)), derivative_filter=derivative_filter,
                    name='inner_pid')


def _fmt_inner(m):
    gm = f'{"-" if m.gain_margin_down else " "}{m.gain_margin_db:5.1f}'
    return (f'PM {m.phase_margin_deg:6.1f} deg  GM {gm} dB  DM {m.delay_margin_s:6.3f} s  '
            f'wc {m.crossover:6.3f} rad/s  Ms {m.ms:5.2f}'
            + ('' if m.stable else '  UNSTABLE'))


def scaled_schedule(anchor, anchor_speed, plants, cap=1.0):
    """The inner PID ``anchor`` (designed at ``anchor_speed``) carried to each plant by the
    fin's authority: its gains x |G_anchor(j w_c)| / |G_U(j w_c)| at the anchor's inner
    crossover w_c (a loop of the same shape: for the pitch-only form (U_a / U)^2, the fin
    moment's U^2), at most ``cap`` (below the anchor speed the fin saturates before more gain
    helps). Returns (speeds, kp, ki, kd) for ``inner_pid.schedule.*``."""
    plants = sorted(plants, key=lambda p: p.speed)
    ref = min(plants, key=lambda p: abs(p.speed - anchor_speed))
    wc = inner_margins(ref, anchor).crossover
    g_ref = abs(ref.response(np.array([1j * wc]))[0])
    speeds, kp, ki, kd = [], [], [], []
    for p in plants:
        f = min(cap, g_ref / abs(p.response(np.array([1j * wc]))[0]))
        speeds.append(p.speed)
        kp.append(round(float(anchor.kp * f), 4))
        ki.append(round(float(anchor.ki * f), 4))
        kd.append(round(float(anchor.kd * f), 4))
    return tuple(speeds), tuple(kp), tuple(ki), tuple(kd)


def config_schedule(cfg):
    """(speeds, kp, ki, kd) of a configuration's inner schedule, or None (fixed gains)."""
    sch = getattr(cfg, 'inner_schedule', None)
    if sch is None or not getattr(cfg, 'inner_scheduled', False):
        return None
    return sch.speeds, sch.kp, sch.ki, sch.kd


def file_schedule(files):
    """(speeds, kp, ki, kd) of ``inner_pid.schedule.*`` in shipped parameter files."""
    from auv_depth_control.parameters.controller import CONTROLLER_PARAMS
    from auv_depth_control.parameters.files import find_config
    from auv_depth_control.parameters.schema import load_yaml_params
    p = load_yaml_params([find_config(f) for f in files], 'depth_controller', CONTROLLER_PARAMS)
    return tuple(tuple(p[f'inner_pid.schedule.{k}']) for k in ('speeds', 'kp', 'ki', 'kd'))


def speed_point_lines(cfg, plants, tau=0.1, dt=0.02, targets=None, schedule=None):
    """Lines of the inner-loop margins of ``cfg`` at each plant's speed (``schedule``, else
    its scheduled gains there, else its fixed inner PID): the bare loop (lag and hold) and
    with the latency budget and the rate limiter's DF, marked against the stated targets."""
    t = dict(SCHEDULE_TARGETS, **(targets or {}))
    sch = schedule or config_schedule(cfg)
    out = []
    for p in plants:
        g = cfg.inner_pid if sch is None else schedule_gains(
            *sch, p.speed, derivative_filter=cfg.inner_pid.derivative_filter)
        bare = inner_margins(p, g, tau, dt)
        budget = inner_margins(p, g, tau, dt, t['latency'], t['rate_x'])
        ok = 'meets' if budget.stable and _score(budget, t) >= 1.0 else 'MISSES'
        out.append(f'  {p.name:22s} kp {g.kp:6.4g} ki {g.ki:6.4g} kd {g.kd:6.4g}')
        out.append(f'      lag+hold:        {_fmt_inner(bare)}')
        out.append(f'      +{t["latency"]:g} s, DF x{t["rate_x"]:g}: {_fmt_inner(budget)}  '
                   f'{ok} PM>={t["pm"]:g} GM>={t["gm"]:g} DM>={t["dm"]:g}')
    return out


def _fmt(m):
    return (f'PM {m.phase_margin_deg:6.1f} deg  GM {m.gain_margin_db:6.1f} dB  '
            f'DM {m.delay_margin_s:6.3f} s  wc {m.crossover:6.3f} rad/s  Ms {m.ms:5.2f}')


# Every shipped configuration: (label, parameter files over the schema defaults, mode, the
# plant preset it is meant for). zn_table1.yaml holds the gains of paper.yaml (paper pid).
SHIPPED = (
    ('paper fuzzy_lead', ('paper.yaml',), 'fuzzy_lead', 'table1'),
    ('paper fuzzy', ('paper.yaml',), 'fuzzy', 'table1'),
    ('paper pid (Z-N, = zn_table1)', ('paper.yaml',), 'pid', 'table1'),
    ('beyond_paper fuzzy_lead', ('paper.yaml', 'beyond_paper.yaml'), 'fuzzy_lead', 'table1'),
    ('zn_paper_eq6 pid', ('paper.yaml', 'zn_paper_eq6.yaml'), 'pid', 'paper_eq6'),
    ('zn_paper_eq8_9 pid', ('paper.yaml', 'zn_paper_eq8_9.yaml'), 'pid', 'paper_eq8_9'),
    ('vehicle pid (default)', ('autopilot.yaml',), 'pid', 'table1'),
    ('vehicle fuzzy', ('autopilot.yaml',), 'fuzzy', 'table1'),
    ('vehicle pid', ('autopilot.yaml',), 'pid', 'paper_eq8_9'),
    ('vehicle fuzzy', ('autopilot.yaml',), 'fuzzy', 'paper_eq8_9'),
)


def shipped_config(files, mode):
    """The DualLoopConfig of shipped parameter files (config/), in order, with ``mode``."""
    from auv_depth_control.parameters.controller import controller_from_params, CONTROLLER_PARAMS
    from auv_depth_control.parameters.files import find_config
    from auv_depth_control.parameters.schema import load_yaml_params
    p = load_yaml_params([find_config(f) for f in files], 'depth_controller', CONTROLLER_PARAMS)
    p['mode'] = mode
    return controller_from_params(p)[0]


def _vehicle_configs():
    seen = []
    for name, files, mode, _ in SHIPPED:
        if files == ('autopilot.yaml',) and (name, mode) not in [(n, m) for n, m, _ in seen]:
            seen.append((name, mode, shipped_config(files, mode)))
    return seen


def speed_point_section(dt):
    """The inner loop's margins at each speed point of the envelope, for the shipped vehicle
    configurations: the REMUS 100 at SCHEDULE_SPEEDS (pitch-only form and the full heave-pitch
    form) and table1 at its 3 m/s. Without auv_plant_sim (a vehicle-only install) the REMUS
    rows are left out, said so."""
    t = SCHEDULE_TARGETS
    out = ['', f'Inner loop at each speed point (issue 17): stern plane lag 0.1 s, hold '
           f'{dt / 2:.3f} s; the second line adds the latency budget {t["latency"]} s and the '
           f'rate limiter at {t["rate_x"]}x its onset (describing function). Targets: PM >= '
           f'{t["pm"]:g} deg, GM >= {t["gm"]:g} dB (either way: "-" marks a gain reduction '
           f'that destabilizes, an unstable plant), DM >= {t["dm"]:g} s beyond all that.']
    try:
        plants = remus_pitch_plants() + remus_pitch_plants(form='full')
    except ImportError:
        plants = []
        out.append('  (auv_plant_sim not installed: the REMUS 100 rows are left out)')
    plants.append(PitchPlant.from_model(model_from_preset('table1')))
    seen = set()
    for name, mode, cfg in _vehicle_configs():
        key = (cfg.inner_pid, config_schedule(cfg))
        if key in seen:
            continue   # the same inner loop as a configuration above (the mode is outer)
        seen.add(key)
        sch = config_schedule(cfg)
        out.append(f'{name} (autopilot.yaml, mode {mode}; inner PID '
                   + ('fixed' if sch is None else f'scheduled over {list(sch[0])} m/s') + '):')
        out += speed_point_lines(cfg, plants, dt=dt)
        if sch is None:
            table = file_schedule(('autopilot.yaml',))
            out.append(f'{name} with the table inner_pid.schedule.* of autopilot.yaml '
                       f'(speeds {list(table[0])} m/s; the gains where the dual loop uses it):')
            out += speed_point_lines(cfg, plants, dt=dt, schedule=table)
    return out


def schedule_design_section(dt):
    """``design_schedule`` on the REMUS pitch-only plants (each also stable on the full
    form) and table1, and the gains carried from the fixed vehicle PID by the fin's
    authority (``scaled_schedule``)."""
    full = {p.speed: p for p in remus_pitch_plants(form='full')}
    plants = remus_pitch_plants() + [PitchPlant.from_model(model_from_preset('table1'))]
    d = design_schedule(plants, dt=dt, also_stable=full)
    out = ['', 'design_schedule (MIGO: max ki under the targets with the budget; stable on '
           'the full REMUS form too):']
    for p, g, m in zip(d.plants, d.gains, d.margins):
        out.append(f'  {p.name:22s} kp {g.kp:6.4g} ki {g.ki:6.4g} kd {g.kd:6.4g}  '
                   f'{_fmt_inner(m)}')
    base = default_inner()
    sp, kp, ki, kd = scaled_schedule(base, FIXED_GAINS_SPEED, remus_pitch_plants())
    out.append(f'scaled_schedule of the fixed inner PID from {FIXED_GAINS_SPEED} m/s: speeds '
               f'{list(sp)} kp {list(kp)} ki {list(ki)} kd {list(kd)}')
    return out


def default_inner():
    from auv_depth_control.parameters.controller import default_controller_config
    return default_controller_config().inner_pid


def main(argv=None):
    p = cli.ArgumentParser(prog='loop_design',
                           description='Margins of both loops of every shipped '
                           'configuration; with --design, the numeric design.')
    p.add_argument('--preset', default='table1', choices=sorted(PRESETS),
                   help='plant of the --design run')
    p.add_argument('--tau', type=cli.nonnegative(10.0, 's'), default=0.1,
                   help='actuator lag, s (0 to 10)')
    p.add_argument('--rate-limit', type=cli.positive(100.0, 'rad/s'), default=0.5,
                   help='actuator rate limit, rad/s (> 0, at most 100)')
    p.add_argument('--rate', type=cli.number(0.1, 10000.0, unit='Hz'), default=50.0,
                   help='control rate, Hz (0.1 to 10000)')
    p.add_argument('--design', action='store_true', help='run the numeric design too')
    p.add_argument('--design-schedule', action='store_true',
                   help='design the inner PID at each REMUS speed point (issue 17) too')
    p.add_argument('--out', type=cli.output_file,
                   help='also write the output here (e.g. docs/margins.md)')
    args = p.parse_args(argv)
    dt = 1.0 / args.rate
    lines = [f'actuator lag 0 and {args.tau} s, rate limit {args.rate_limit} rad/s, '
             f'{args.rate} Hz (hold delay {dt / 2:.3f} s); each configuration on the plant '
             'preset it is meant for (vehicle: also paper_eq8_9)']
    for name, files, mode, preset in SHIPPED:
        cfg = shipped_config(files, mode)
        model = model_from_preset(preset)
        lines.append(f'{name} on {preset} ({" + ".join(files)}, mode {mode})')
        for tau in (0.0, args.tau):
            lm = loop_margins(cfg, model, tau, dt, args.rate_limit)
            lines.append(f'  tau={tau:4.2f}  inner: {_fmt(lm.inner)}')
            lines.append(f'             outer: {_fmt(lm.outer)}')
            if math.isfinite(lm.rate_limit_amplitude):
                lines.append(f'             rate limit: a delta_s swing of '
                             f'{lm.rate_limit_amplitude:.3g} rad at the inner crossover eats '
                             'the PM')
            else:
                lines.append('             rate limit: no phase margin to eat (the loop is '
                             'unstable or has no crossover)')
    lines += speed_point_section(dt)
    if args.design_schedule:
        lines += schedule_design_section(dt)
    for line in lines:
        print(line)
    if args.design:
        model = model_from_preset(args.preset)
        r = design(model, args.tau, dt, args.rate_limit)
        out = [f'design on {args.preset} (worst case over the robustness set):']
        for loop, g in (('inner_pid', r.inner), ('outer_pid', r.outer)):
            out.append(f'  {loop}: kp {g.kp:.4g} ki {g.ki:.4g} kd {g.kd:.4g} '
                       f'derivative_filter {g.derivative_filter:.4g}')
        out.append(f'  inner worst: {_fmt(r.worst_inner)}')
        out.append(f'  outer worst: {_fmt(r.worst_outer)}')
        for line in out:
            print(line)
        lines += out
    if args.out:
        with open(args.out, 'w') as f:
            f.write('# Loop margins of the shipped configurations\n\n'
                    'Generated by `loop_design --out docs/margins.md` '
                    '(auv_depth_control.design). PM phase margin, GM gain margin, DM delay '
                    'margin, wc crossover, Ms maximum sensitivity; inner = pitch loop, outer = '
                    'depth loop around the closed inner loop (fuzzy modes: the small-signal '
                    'slopes of the map).\n\n```\n' + '\n'.join(lines) + '\n```\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())


# -- the pitch the fin can hold (issue 17: the reference plans the dive rate from it) --------

HOLD_SPEEDS = (0.5, 0.6, 0.8, 1.0, 1.5, 2.0, 2.5, 3.0)   # m/s
HOLD_MAX = 1.5   # rad: "any pitch" (no steady dive below this: the fin can loop the vehicle)


def holdable_pitch(speeds=HOLD_SPEEDS, delta_limit=0.4, margin=0.1, model=None):
    """The pitch (rad, > 0) the REMUS 100 can hold in a steady dive at each speed with the
    stern plane at ``delta_limit - margin`` (rad; the margin is left for control): the
    steady state of the nonlinear depth plane (w_dot = q_dot = 0, q = 0) with that fin angle
    (its post-stall lift included), solved for (w, theta); HOLD_MAX where the fin can pitch
    the vehicle past any steady dive. From the vehicle model registered as
    ``remus100_holdable`` in the ``VEHICLE_MODELS`` entry-point group (auv_plant_sim's
    ``remus.holdable_pitch``; design time only): ImportError without it."""
    from importlib.metadata import entry_points
    found = [e for e in entry_points(group=VEHICLE_MODELS) if e.name == 'remus100_holdable']
    if not found:
        raise ImportError(f'no {VEHICLE_MODELS} entry point named remus100_holdable '
                          '(auv_plant_sim provides it)')
    return found[0].load()(speeds, delta_limit, margin, model, HOLD_MAX)


def holdable_lines(delta_limit=0.4, margin=0.1, pitch_limit=None):
    """The table of ``holdable_pitch`` as text lines (``loop_design --holdable``)."""
    hp = holdable_pitch(HOLD_SPEEDS, delta_limit, margin)
    lines = [f'pitch the fin can hold, REMUS 100, stern plane {delta_limit} - {margin} rad:']
    for u, th in zip(HOLD_SPEEDS, hp):
        note = '' if pitch_limit is None or th >= pitch_limit else ' (below pitch_limit)'
        lines.append(f'  U {u:4.2f} m/s: {math.degrees(th):6.2f} deg{note}')
    return lines
