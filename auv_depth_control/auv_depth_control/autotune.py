"""Design of the scheduled autopilot for an identified vehicle (pure numpy/scipy, no ROS).

Input: a family of identified depth-plane models, one per speed point (``identify`` writes
it), and the stated actuator (limit, rate limit, lag) with a latency budget. Output: the gains
at every speed point and a parameter overlay for the controller.

- Inner pitch PID at each speed point: ``design.design_inner`` on the identified pitch
  dynamics with the heave frozen (the form the shipped schedule is designed on), the closed
  loop required stable on the full heave-pitch form where the data showed one: margins at
  every crossover with
  the fin's lag, the hold, the latency budget and the rate limiter's describing function,
  Nyquist stability (an open-loop unstable vehicle is judged right), the largest integral
  gain once PM, GM and DM are met, the most robust design where they cannot all be; the
  closed loop must also stay stable on the coefficient-uncertainty corners (fin and pitch
  dynamics x (1 -+ max(``uncertainty``, the 95 % intervals))).
- Outer depth PD+I, once, at the design speed (the middle speed point): with speed scheduling
  the controller scales its output by U_design / U, so the outer loop stays the same at every
  speed the inner schedule holds; its margins are checked at every point (through the closed
  inner loop and the identified z/delta_s).
- Reference-model limits from the pitch the fin can hold: theta_hold(U) = |theta/delta_s|(0)
  fin_reserve delta_limit, the smallest over the speed points, bounds pitch_limit.
- Observer noise levels from the data (the residual std of each channel).
"""

from dataclasses import dataclass, replace
import math

import numpy as np

from auv_depth_control.design import (
    design_inner,
    FIXED_GAINS,
    inner_margins,
    margins,
    PitchPlant,
    rate_limiter_df,
    SCHEDULE_TARGETS,
    VEHICLE_MODELS,
)
from auv_depth_control.exceptions import ConfigError
from auv_depth_control.model import PlantModel
from auv_depth_control.pid import PidGains

__all__ = ['Actuator', 'Criteria', 'Targets', 'FinLoopPlant', 'OuterPath',
           'fin_loop_margins', 'extrapolate', 'LinearPoint', 'PointDesign', 'TuneResult',
           'tune_family', 'overlay', 'load_family', 'FinAuthority', 'fin_authority',
           'surface_departure', 'main']

# The outer loop's frequency grid.
W = np.logspace(-3, 2.5, 1500)
# Where the shipped unscheduled inner gains (design.FIXED_GAINS) suit best: the REMUS 100's
# pitch plant at 1.5 m/s, theta/delta_s = M_delta_s / (s^2 - M_q s - M_theta) (w frozen).
_REFERENCE_PITCH = PitchPlant(np.array([[-0.4967, -0.7083], [1.0, 0.0]]),
                              np.array([-1.5958, 0.0]), np.array([0.0, 1.0]), 'ref', 1.5)


@dataclass(frozen=True)
class Actuator:
    limit: float = 0.4          # rad
    rate_limit: float = 0.5     # rad/s
    time_constant: float = 0.1  # s
    latency: float = 0.08       # s, transport delay budget (servo + bus)

    def __post_init__(self):
        for name in ('limit', 'rate_limit'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ConfigError(f'actuator.{name}: must be finite and > 0, got {v}')
        for name in ('time_constant', 'latency'):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 <= v <= 2.0):
                raise ConfigError(f'actuator.{name}: must be in [0, 2] s, got {v}')


@dataclass(frozen=True)
class Targets:
    pm: float = 45.0            # deg
    gm: float = 8.0             # dB
    dm: float = 0.15            # s, beyond the lag and the latency budget
    uncertainty: float = 0.2    # relative coefficient uncertainty the design must tolerate
    ms: float = 1.8             # maximum sensitivity of the inner loop (noise, robustness)
    outer_pm: float = 50.0
    outer_gm: float = 10.0
    # Fraction of delta_limit the steady pitch of pitch_limit may use: the whole fin, because
    # the reference plans its dive rate as speed_margin (0.87) U sin(pitch_limit), so that a
    # steady dive at that rate holds 0.87 of that pitch with 0.87 of the fin, and the pitch
    # guard pulls the bound back beyond it. Half of it (0.5, before) gave table1 a pitch
    # limit of 0.12 rad, a 0.31 m/s dive rate: too slow for a 10 m step in 20 s and for the
    # issue-9 sinusoid (0.52 m/s peak rate).
    fin_reserve: float = 1.0
    fin_rate: float = 0.1       # rad/s, RMS stern-plane rate at the hold with the data's noise
    # Outer crossover <= this x the slowest inner crossover. With the outer loop's margins
    # taken through the inner loop as it tracks (derivative on the measurement), 0.2 was
    # binding and left table1's sinusoid at 0.0503 m RMS; with it off (1.0) the 1 m step
    # overshot 2.9 %.
    separation: float = 0.3


@dataclass(frozen=True)
class PointDesign:
    speed: float
    model: PlantModel
    linear: 'LinearPoint'
    inner: PidGains
    inner_margins: object      # design.InnerMargins at the point (latency budget, DF)
    corners_stable: bool       # the closed inner loop stable on every uncertainty corner
    outer_margins: object      # outer loop at this speed with the scheduled inner gains
    pitch_hold: float          # rad, steady pitch the fin reserve holds

    def met(self, tg: 'Targets') -> bool:
        m = self.inner_margins
        return bool(m.stable and self.corners_stable and m.phase_margin_deg >= tg.pm - 0.05
                    and m.gain_margin_db >= tg.gm - 0.05 and m.delay_margin_s >= tg.dm - 1e-3)


@dataclass(frozen=True)
class TuneResult:
    points: tuple
    outer: PidGains
    design_speed: float
    pitch_limit: float
    max_rate: float
    actuator: Actuator
    targets: Targets
    dt: float
    noise: dict

    def table(self) -> list[str]:
        rows = ['| U m/s | inner kp | ki | kd | inner PM deg | GM dB | DM s | corners stable '
                '| outer PM deg | GM dB | pitch held rad | targets |', '|' + '---|' * 12]
        for p in self.points:
            mi, mo = p.inner_margins, p.outer_margins
            rows.append(f'| {p.speed:g} | {p.inner.kp:.3f} | {p.inner.ki:.3f} | '
                        f'{p.inner.kd:.3f} | {mi.phase_margin_deg:.1f} | '
                        f'{mi.gain_margin_db:.1f} | {mi.delay_margin_s:.3f} | '
                        f'{"yes" if p.corners_stable else "NO"} | {mo.phase_margin_deg:.1f} '
                        f'| {mo.gain_margin_db:.1f} | {p.pitch_hold:.3f} | '
                        f'{"met" if p.met(self.targets) else "MISSED"} |')
        return rows


@dataclass(frozen=True)
class LinearPoint:
    """The small-signal depth plane at one speed: x_dot = A x + B delta_s, pitch = the last
    state, z_dot = depth_row . x (states [q, theta] or [w, q, theta])."""

    speed: float
    a: np.ndarray
    b: np.ndarray
    depth_row: np.ndarray
    # The identified cross-flow drag of a heave-pitch fit, (Z_ww, Z_qq, M_ww, M_qq): the rows
    # w_dot and q_dot gain Z_ww w|w| + Z_qq q|q| (M_.. alike); () for a pitch fit.
    drag: tuple = ()
    # The fit's constant terms, per unit mass / pitch inertia: (c_w, c_q) of a heave-pitch
    # fit, (c_q,) of a pitch fit; () where the family has none (taken as 0). They lump the
    # trim (buoyancy, weight moment, a fin or pitch-sensor zero offset) at w = q = theta = 0.
    trim: tuple = ()

    @classmethod
    def from_model(cls, speed, model: PlantModel):
        a_q, a_t, b, a_z = model.coefficients
        return cls(speed, np.array([[a_q, a_t], [1.0, 0.0]]), np.array([b, 0.0]),
                   np.array([0.0, a_z]))

    def scaled(self, fin=1.0, dyn=1.0):
        """Uncertainty corner: the fin effectiveness x ``fin``, the pitch row's dynamics
        (all but the kinematic theta_dot = q) x ``dyn``."""
        a = self.a.copy()
        a[:-1] *= dyn
        return LinearPoint(self.speed, a, self.b * fin, self.depth_row, self.drag, self.trim)

    def at_speed(self, u) -> 'LinearPoint':
        """This fit scaled to the speed ``u`` (m/s) by the usual hydrodynamic similarity: the
        velocity terms of the dynamics rows (Z_w, Z_q, M_w, M_q) x U, the fin (B) x U^2, the
        restoring terms (the theta column: gravity, buoyancy) and the cross-flow drag
        unchanged, the depth row's -U x U. A first model where the vehicle cannot yet be
        held for the manoeuvre (tune --extrapolate), to be identified again."""
        u = float(u)
        if not (math.isfinite(u) and u > 0.0):
            raise ConfigError(f'tune: --extrapolate: a speed must be finite and > 0, got {u}')
        r = u / self.speed
        a = self.a.copy()
        a[:-1, :-1] *= r
        row = self.depth_row.copy()
        row[-1] *= r
        # The trim terms unchanged (buoyancy and weight do not scale with U; a hydrodynamic
        # offset would, as U^2: unknown from one speed).
        return LinearPoint(u, a, self.b * r * r, row, self.drag, self.trim)

    def model(self) -> PlantModel:
        """The structured pitch model of this point (heave frozen)."""
        a_q, a_t = self.a[-2, -2], self.a[-2, -1]
        return PlantModel(a_q=float(a_q), a_theta=float(a_t), b_delta=float(self.b[-2]),
                          a_z=float(self.depth_row[-1]), name=f'scaled@{self.speed:g}')

    def pitch_only(self) -> 'LinearPoint':
        """The pitch part with the heave frozen (w = 0): the form the schedule is designed on
        (the full heave-pitch form is open-loop unstable for a vehicle with a Munk moment;
        the design checks its stability instead)."""
        if len(self.b) == 2:
            return self
        return LinearPoint(self.speed, self.a[1:, 1:].copy(), self.b[1:].copy(),
                           np.array([0.0, self.depth_row[2]]))

    def pitch_plant(self) -> PitchPlant:
        """theta/delta_s as design.PitchPlant (what design_inner designs on)."""
        c = np.zeros(len(self.b))
        c[-1] = 1.0
        return PitchPlant(self.a, self.b, c, f'identified@{self.speed:g}', self.speed)

    def responses(self, w):
        """theta/delta_s and z/delta_s on the grid w (complex arrays)."""
        return self.responses_at(1j * np.asarray(w, float))

    def responses_at(self, s):
        """theta/delta_s and z/delta_s at the complex points s."""
        s = np.asarray(s, complex)
        n = len(self.b)
        m = s[:, None, None] * np.eye(n)[None] - self.a[None]
        x = np.linalg.solve(m, np.broadcast_to(self.b, (len(s), n))[..., None])[..., 0]
        return x[:, -1], (x @ self.depth_row) / s


@dataclass(frozen=True)
class OuterPath:
    """The depth loop as the fin sees it at one speed point: the outer PD+I ``gains`` (on
    the depth, derivative unfiltered as design_outer takes it) and the speed schedule's
    factor ``ratio`` = U_design / U on its output (the pitch reference)."""

    gains: PidGains
    ratio: float

    def fr(self, s):
        g = self.gains
        return self.ratio * (g.kp + g.ki / s + g.kd * s)


@dataclass(frozen=True)
class FinLoopPlant:
    """The vehicle as the inner PID ``shape`` sees it with the depth loop closed: the loop
    broken at the fin command, both loops closed, is L = -C A e^(-s d) G_eff with
    G_eff = theta/delta_s - outer(s) (C_ref / C) z/delta_s (the pitch reference reaches
    the fin through C_ref = kp + ki / s: the inner derivative acts on the measured pitch
    rate), so that design.inner_margins (Nyquist with the open-loop unstable poles of the
    full heave-pitch form, margins at every crossover) judges the loop the vehicle closes.
    C_ref / C does not depend on kp: one G_eff serves every loop gain of a shape."""

    point: 'LinearPoint'
    outer: OuterPath
    shape: PidGains

    def response(self, s):
        s = np.asarray(s, complex)
        g_th, g_z = self.point.responses_at(s)
        g = self.shape
        if g.derivative_on == 'error':
            ratio = 1.0
        else:
            ratio = _pid_fr(replace(g, kd=0.0), s) / _pid_fr(g, s)
        return g_th - self.outer.fr(s) * ratio * g_z

    def unstable_poles(self, eps=0.0):
        # The outer PD+I's integrator sits at s = 0, inside the shifted contour; C's zeros
        # (the poles of C_ref / C) are in the left half-plane for positive gains.
        return int(np.sum(np.linalg.eigvals(self.point.a).real > eps))


def _pid_fr(g, s):
    c = g.kp + g.ki / s
    if g.kd > 0.0:
        c = c + g.kd * s / (g.derivative_filter * s + 1.0)
    return c


def _inner_fr(pt, g, tau, delay, w=W):
    """Open inner loop L = -C A e^(-s delay) G (design.inner_loop's convention), C A e^(-s d)
    and z/delta_s on the grid w."""
    s = 1j * w
    g_th, g_z = pt.responses(w)
    cap = _pid_fr(g, s) / (tau * s + 1.0) * np.exp(-s * delay)
    return -cap * g_th, cap, g_z


# The PID shapes the grid design tries: the integral zero ki / kp (rad/s) and the derivative
# time kd / kp (s); the loop gain kp is the third axis, evaluated at once for every value.
_ZI = np.geomspace(0.02, 5.0, 18)
_TD = np.concatenate([[0.0], np.geomspace(0.05, 6.0, 16)])
_WG = np.logspace(-2.5, 2.5, 700)
# The integral zero at most this fraction of the inner crossover: a zero closer to it (what
# maximizing ki alone picks) gives the pitch loop an overshoot and a slow tail that the depth
# loop then shows as a step overshoot, and a loop that a rate-saturated fin (a lower effective
# gain) pushes towards the PI's phase lag.
ZERO_FRACTION = 0.25
# The derivative time at most TD_CROSSOVER / crossover: the derivative acts on the measured
# pitch rate, so near the crossover the pitch reference reaches the fin at about
# 1 / (kd / kp x w_c) of the loop's gain; ranked by ki alone, the grid took kd / kp = 3.2 s at a
# 2.2 rad/s crossover on the REMUS at 1.0 m/s, whose pitch then followed so slowly that a
# 10 m step settled in 48 s (39.9 s at kd / kp 1.2 s).
TD_CROSSOVER = 3.0


def grid_inner(plant, act: Actuator, tg: Targets, dt=0.02, tf=0.05, k_range=(0.05, 20.0),
               hf_max=60.0):
    """Inner PID candidates on ``plant`` (design.PitchPlant), best first: on the grid of
    shapes (ki / kp in ``_ZI``, kd / kp in ``_TD``) x loop gains kp (geometric, ``k_range``),
    the margins of L(s) = C A e^(-s (dt/2 + latency)) N(-G) (lag, hold, latency budget, the
    rate limiter's describing function N as in design.inner_margins) evaluated for every kp of
    a shape at once (the phase of L does not depend on kp: the phase crossovers and the phase
    at each gain crossover are looked up, not searched). Feasible: PM >= tg.pm, |GM| >=
    tg.gm, DM >= tg.dm (every crossover), Ms <= tg.ms, kp + kd / tf <= hf_max, the integral
    zero <= ZERO_FRACTION x the crossover, kd / kp <= TD_CROSSOVER / the crossover. Ranked
    by ki (MIGO within those shape bounds).
    Returns [(ki, PidGains)] (stability is checked by the caller with design.inner_margins:
    the count of encirclements is not in this screen)."""
    w = _WG
    s = 1j * w
    lag = 1.0 / (act.time_constant * s + 1.0) if act.time_constant > 0.0 else 1.0
    n_rl = rate_limiter_df(SCHEDULE_TARGETS['rate_x'], 512)
    base = -plant.response(s) * lag * np.exp(-s * (0.5 * dt + act.latency)) * n_rl
    kps = np.geomspace(k_range[0], k_range[1], 90)
    stable_plant = plant.unstable_poles(1e-9) == 0
    out = []
    for td in _TD:
        d = td * s / (tf * s + 1.0)
        for zi in _ZI:
            l1 = (1.0 + zi / s + d) * base
            ph = np.unwrap(np.angle(l1))
            lag_to = (np.degrees(ph) + 180.0) % 360.0
            pm_w = np.minimum(lag_to, 360.0 - lag_to)
            dm_w = np.radians(lag_to) / w
            kk = np.floor((ph + np.pi) / (2 * np.pi))
            jp = np.nonzero(np.diff(kk) != 0)[0]
            g_p = np.sqrt(np.abs(l1[jp]) * np.abs(l1[jp + 1]))
            lm = np.log(kps[:, None] * np.abs(l1)[None, :])
            cross = np.sign(lm[:, :-1]) != np.sign(lm[:, 1:])
            has = cross.any(axis=1)
            pm = np.where(cross, pm_w[None, :-1], np.inf).min(axis=1)
            dm = np.where(cross, dm_w[None, :-1], np.inf).min(axis=1)
            wc = np.where(cross, w[None, :-1], 0.0).max(axis=1)
            gdb = 20.0 * np.log10(kps[:, None] * g_p[None, :])
            if not len(jp):
                gm = np.full(len(kps), np.inf)
            elif stable_plant:
                # An open-loop stable plant: every phase crossover below 1 (a gain rise
                # destabilizes; above 1 the loop encircles -1).
                gm = np.where((gdb < 0.0).all(axis=1), -gdb.max(axis=1), -np.inf)
            else:
                gm = np.abs(gdb).min(axis=1)
            ms = np.max(1.0 / np.abs(1.0 + kps[:, None] * l1[None, :]), axis=1)
            ok = (has & (pm >= tg.pm) & (gm >= tg.gm) & (dm >= tg.dm) & (ms <= tg.ms)
                  & (kps * (1.0 + td / tf) <= hf_max) & (zi <= ZERO_FRACTION * wc)
                  & (td * wc <= TD_CROSSOVER))
            for kp in kps[ok]:
                out.append((float(kp * zi), PidGains(kp=float(kp), ki=float(kp * zi),
                                                     kd=float(kp * td), derivative_filter=tf,
                                                     name='inner_pid')))
    out.sort(key=lambda c: -c[0])
    return out


def fin_loop_margins(pt: 'LinearPoint', g: PidGains, outer: OuterPath, act: Actuator,
                     dt=0.02):
    """design.InnerMargins of the loop broken at the fin with both loops closed on the full
    identified form (FinLoopPlant; small signal: no describing function)."""
    return inner_margins(FinLoopPlant(pt, outer, g), g, act.time_constant, dt, act.latency)


def design_inner_at(pt: LinearPoint, act: Actuator, tg: Targets, dt=0.02, rel=0.2, seed=1):
    """The inner PID at one speed point: the best of ``grid_inner``'s candidates (the largest
    ki with the integral zero well below the crossover) whose closed loop
    design.inner_margins finds stable and within the targets on the pitch plant, stable on
    the full heave-pitch form and on every uncertainty corner. Where no candidate
    passes, the differential evolution of ``design_inner_de`` (the most robust design where
    the targets cannot all be met). Returns (gains, margins, corners stable)."""
    plant = pt.pitch_only().pitch_plant()
    full = pt.pitch_plant()
    k = abs(_REFERENCE_PITCH.response(np.array([1j]))[0]) / abs(
        plant.response(np.array([1j]))[0])
    corners = [pt.pitch_only().scaled(f, d).pitch_plant() for f in (1 - rel, 1 + rel)
               for d in (1 - rel, 1 + rel)]
    cands = grid_inner(plant, act, tg, dt, 0.05, (0.05 * k, 20.0 * k),
                       SCHEDULE_TARGETS['max_hf_gain'] * k)
    for _, g in cands[:40]:
        m = inner_margins(plant, g, act.time_constant, dt, act.latency,
                          SCHEDULE_TARGETS['rate_x'])
        if not (m.stable and m.phase_margin_deg >= tg.pm - 0.05
                and m.gain_margin_db >= tg.gm - 0.05 and m.delay_margin_s >= tg.dm - 1e-3):
            continue
        if full is not plant and not inner_margins(full, g, act.time_constant, dt).stable:
            continue
        if all(inner_margins(c, g, act.time_constant, dt, act.latency).stable
               for c in corners):
            return g, m, True
    return design_inner_de(pt, act, tg, dt, rel, seed)


def design_inner_de(pt: LinearPoint, act: Actuator, tg: Targets, dt=0.02, rel=0.2, seed=1):
    """The inner PID at one speed point (the module docstring), seeded with the shipped gains
    scaled by the fin's authority |theta/delta_s| at 1 rad/s against the REMUS 100's at
    1.5 m/s, the search box scaled alike. Returns (gains, margins, corners stable)."""
    plant = pt.pitch_only().pitch_plant()
    full = pt.pitch_plant()
    k = abs(_REFERENCE_PITCH.response(np.array([1j]))[0]) / abs(
        plant.response(np.array([1j]))[0])
    x0 = [g * k for g in FIXED_GAINS]
    bounds = ((0.05 * k, 20.0 * k), (0.02 * k, 20.0 * k), (0.0, 8.0 * k))
    t = dict(SCHEDULE_TARGETS, pm=tg.pm, gm=tg.gm, dm=tg.dm, ms=tg.ms, latency=act.latency)
    t['max_hf_gain'] = SCHEDULE_TARGETS['max_hf_gain'] * k
    g, m = design_inner(plant, act.time_constant, dt, 0.05, t, seed, 30, bounds=bounds,
                        x0=x0, also_stable=full if full is not plant else None)
    corners = [pt.pitch_only().scaled(f, d).pitch_plant() for f in (1 - rel, 1 + rel)
               for d in (1 - rel, 1 + rel)]
    ok = all(inner_margins(c, g, act.time_constant, dt, act.latency).stable for c in corners)
    return g, m, ok


# The outer loop's derivative time kd / kp, s: at least 1 s (the depth loop's damping comes
# from it; 0.5 s, which the highest crossover alone picks, gave table1's 1 m step a 13 %
# overshoot at 80 deg of phase margin).
OUTER_KD_RATIOS = (1.0, 2.0, 4.0)


def design_outer(points, design_index, act, tg, dt=0.02, max_crossover=math.inf, fixed=None):
    """Outer PD+I at the design speed, margins checked at every speed point (scheduled: the
    controller scales its output by U_d / U): the highest worst-case crossover on a grid of
    (kp, kd / kp in OUTER_KD_RATIOS), ki = kp w_c / 8. ``points``: [(LinearPoint, inner
    gains)]. ``fixed`` (PidGains): no search, the margins of those gains."""
    u_d = points[design_index][0].speed
    s = 1j * W
    parts = []
    for pt, g in points:
        lo, cap, g_z = _inner_fr(pt.pitch_only(), g, act.time_constant,
                                 0.5 * dt + act.latency)
        # z per unit of outer output: theta_ref = -v (U_d / U) -> -C A P -> fin -> z. The
        # inner derivative acts on the measured pitch rate (inner_pid.derivative_on
        # measurement), not on the pitch reference: theta_ref reaches the fin through
        # kp + ki / s only (with the whole C here, as before, the outer loop was designed for
        # a pitch loop that tracks faster than it does: 11 % overshoot on a 1 m step).
        ref = cap if g.derivative_on == 'error' else cap * _pid_fr(
            replace(g, kd=0.0), s) / _pid_fr(g, s)
        parts.append((u_d / pt.speed) * g_z * ref / (1.0 + lo))

    def loops(kp, ki, kd):
        c = kp + ki / s + kd * s
        return [margins(c * z, W) for z in parts]

    if fixed is not None:
        return fixed, loops(fixed.kp, fixed.ki, fixed.kd)
    best = None
    # 2 % steps of kp (24 steps over the range, before, left the best up to 24 % short).
    for kp in np.geomspace(0.01, 1.5, 254):
        for kd_ratio in OUTER_KD_RATIOS:
            kd = kp * kd_ratio
            wc = min(m.crossover for m in loops(kp, 0.0, kd))
            if not (math.isfinite(wc) and wc > 0.0):
                continue
            ki = kp * wc / 8.0
            ms = loops(kp, ki, kd)
            ok = all(math.isfinite(m.phase_margin_deg) and m.phase_margin_deg >= tg.outer_pm
                     and m.gain_margin_db >= tg.outer_gm and m.ms <= 1.6 for m in ms)
            top = max(m.crossover for m in ms)
            if ok and top <= max_crossover and (best is None
                                                or min(m.crossover for m in ms) > best[2]):
                best = (PidGains(kp=float(kp), ki=float(ki), kd=float(kd), name='outer_pid'),
                        ms, min(m.crossover for m in ms))
    if best is None:
        raise ConfigError(f'tune: no outer PD+I meets PM >= {tg.outer_pm} deg and GM >= '
                          f'{tg.outer_gm} dB at every speed point')
    return best[0], best[1]


@dataclass(frozen=True)
class StepCheck:
    """Steps on the identified model (the fitted dynamics with their cross-flow drag, the
    stated actuator: limit, rate limit, lag, latency), the controller of the overlay closing
    the loop: what the linear margins cannot see (rate saturation on a vehicle whose
    heave-pitch is open-loop unstable). A 10 m step (overshoot, limit cycle), a 1 m step
    (overshoot: a weak-fin vehicle met the 10 m step and overshot 1 m by 4.8 %) and the
    issue-9 heave disturbance (0.1 m/s from a hold: the peak deviation), each acceptance's
    target."""

    overshoot: float       # %, of the true depth over the 10 m step
    hold_p2p: float        # m, true depth peak-to-peak over the last 40 s (limit cycle)
    max_pitch: float       # rad
    overshoot_1m: float = math.nan   # %, over the 1 m step (nan: not run)
    heave_peak: float = math.nan     # m, largest |depth - hold| after a 0.1 m/s heave starts

    def met_10m(self, overshoot=2.0, p2p=0.03) -> bool:
        return bool(math.isfinite(self.overshoot) and self.overshoot <= overshoot
                    and self.hold_p2p <= p2p)

    def met(self, criteria: 'Criteria') -> bool:
        """The 10 m step's targets, and the 1 m step's and the heave peak's where
        ``criteria`` sets them (inf: not checked)."""
        c = criteria
        return bool(self.met_10m(c.overshoot, c.p2p)
                    and (math.isinf(c.overshoot_1m) or self.overshoot_1m <= c.overshoot_1m)
                    and (math.isinf(c.heave_peak) or self.heave_peak <= c.heave_peak))


@dataclass(frozen=True)
class Criteria:
    """The nonlinear check's targets (acceptance's): ``issue9`` (the default) also the 1 m
    step's overshoot and the heave disturbance's peak; ``issue13`` (the REMUS table: no 1 m
    step, the heave peak reported without a target) the 10 m step only."""

    overshoot: float = 2.0       # %, 10 m step
    p2p: float = 0.03            # m, the hold after it
    overshoot_1m: float = 2.0    # %, 1 m step; inf: not run
    heave_peak: float = 0.2      # m; inf: not run

    @classmethod
    def named(cls, name):
        if name == 'issue9':
            return cls()
        if name == 'issue13':
            return cls(overshoot_1m=math.inf, heave_peak=math.inf)
        raise ConfigError(f'tune: --criteria: must be issue9 or issue13, got {name!r}')


def _identified_run(pt, values, act, noise, duration, step, seed, with_fin=False,
                    disturbance=None):
    """The ``identified_step`` entry point (auv_plant_sim) on ``pt`` with ``values``."""
    from importlib.metadata import entry_points
    found = [e for e in entry_points(group=VEHICLE_MODELS) if e.name == 'identified_step']
    if not found:
        raise ImportError(f'no {VEHICLE_MODELS} entry point named identified_step '
                          '(auv_plant_sim provides it)')
    from auv_depth_control.parameters.controller import CONTROLLER_PARAMS
    names = {sp.name for sp in CONTROLLER_PARAMS}
    extra = {'with_fin': True} if with_fin else {}
    if disturbance:
        extra['disturbance'] = dict(disturbance)
    return found[0].load()(
        pt.a, pt.b, pt.depth_row, pt.speed, pt.drag or (0.0, 0.0, 0.0, 0.0),
        {k: v for k, v in values.items() if k in names},
        {'limit': act.limit, 'rate_limit': act.rate_limit,
         'time_constant': act.time_constant, 'delay': act.latency},
        noise, duration, step, seed, **extra)


def hold_fin_rate(pt: LinearPoint, values: dict, act: Actuator, noise: float,
                  duration=100.0, window=60.0, seed=6) -> float:
    """RMS stern-plane command rate (rad/s) over the last ``window`` s of a hold on ``pt``
    with depth noise ``noise`` (m std): the noise response the issue-9 hold target bounds."""
    t, _, _, fin = _identified_run(pt, values, act, noise, duration, 0.0, seed, True)
    t, fin = np.asarray(t, float), np.asarray(fin, float)
    m = t >= t[-1] - window
    rate = np.diff(fin[m]) / np.diff(t[m])
    return float(np.sqrt(np.mean(rate * rate))) if len(rate) else math.nan


def _overshoot(t, z, step):
    z = np.asarray(z, float)
    if not np.all(np.isfinite(z)):
        return math.inf, math.inf
    tail = z[np.asarray(t) >= float(t[-1]) - 40.0]
    return (float(100.0 * max(0.0, z.max() - (float(z[0]) + step)) / step),
            float(tail.max() - tail.min()))


# The heave case of the check: acceptance's 0.1 m/s constant heave, here from 20 s of a hold.
HEAVE_RATE, HEAVE_START = 0.1, 20.0


def step_check(pt: LinearPoint, values: dict, act: Actuator, dt=0.02, noise=0.02,
               duration=120.0, step=10.0, seed=7, criteria=None) -> StepCheck:
    """Run the controller parameters ``values`` on ``pt`` (module docstring of StepCheck),
    through the simulator's closed loop of the nodes: the ``identified_step`` entry point of
    the ``design.VEHICLE_MODELS`` group (auv_plant_sim's ``studies.simulate``), so that the
    check steps the one plant and the one controller the nodes run. ImportError without it
    (a vehicle-only install: ``refine_nonlinear`` then says the check did not run).
    ``criteria`` (Criteria, default issue9): the 1 m step and the heave run only where it
    sets their targets and the 10 m step meets its own (a miss is a miss either way)."""
    criteria = Criteria() if criteria is None else criteria
    t, z, theta = _identified_run(pt, values, act, noise, duration, step, seed)
    os10, p2p = _overshoot(t, z, step)
    if not math.isfinite(os10):
        return StepCheck(math.inf, math.inf, math.inf, math.inf, math.inf)
    out = StepCheck(os10, p2p, float(np.max(np.abs(theta))))
    if not out.met_10m(criteria.overshoot, criteria.p2p):
        return out
    if not math.isinf(criteria.overshoot_1m):
        t1, z1, _ = _identified_run(pt, values, act, noise, 60.0, 1.0, seed + 1)
        out = replace(out, overshoot_1m=_overshoot(t1, z1, 1.0)[0])
    if not math.isinf(criteria.heave_peak):
        th, zh, _ = _identified_run(
            pt, values, act, noise, 80.0, 0.0, seed + 2,
            disturbance={'disturbance.heave_rate': HEAVE_RATE,
                         'disturbance.heave_rate_start': HEAVE_START})
        th, zh = np.asarray(th, float), np.asarray(zh, float)
        after = th >= HEAVE_START
        out = replace(out, heave_peak=float(np.max(np.abs(zh[after] - zh[0])))
                      if np.all(np.isfinite(zh)) and after.any() else math.inf)
    return out


# Where the hold's fin rate misses its target: that point's inner kp bounded by
# min(HF_STEP, 0.9 target / measured) x the design's, at most MAX_ATTEMPTS designs in all.
HF_STEP, MAX_ATTEMPTS = 0.85, 4
# The gain factors the nonlinear check tries on a point's linear design, in order.
GAIN_FACTORS = (1.0, 1.5, 2.0, 2.5, 3.0, 4.0)


def tune_family(family, act: Actuator = Actuator(), tg: Targets = Targets(), dt=0.02,
                noise=None, pitch_limit_max=0.31, progress=None, inner_scale=None, outer=None):
    """Design the scheduled autopilot for ``family`` [(LinearPoint, PlantModel, rel_ci)]:
    the small-signal model of each speed point, its structured form, and the largest
    relative 95 % interval of its pitch coefficients (the corners are at max(uncertainty,
    rel_ci), at most 0.5). ``inner_scale``: {speed: a factor on the designed inner PID}
    (``main`` sets it below 1 where the hold's fin rate misses); ``outer``: the outer gains
    to keep (their margins are recomputed), instead of designing them."""
    inner_scale = inner_scale or {}
    family = sorted(family, key=lambda f: f[0].speed)
    if not family:
        raise ConfigError('tune: the family is empty')
    speeds = [f[0].speed for f in family]
    if len(set(speeds)) != len(speeds):
        raise ConfigError(f'tune: two models at the same speed: {speeds}')
    inner = []
    for i, (pt, model, rel_ci) in enumerate(family):
        if progress:
            progress(f'inner loop at {pt.speed:g} m/s ({i + 1}/{len(family)})')
        rel = min(0.5, max(tg.uncertainty, rel_ci))
        g, m, ok = design_inner_at(pt, act, tg, dt, rel)
        c = inner_scale.get(pt.speed, 1.0)
        if c != 1.0:
            g, m, ok = _scaled_inner(pt, g, c, act, dt, rel)
        inner.append((pt, model, g, m, ok))
    design_index = len(family) // 2
    if progress:
        progress(f'outer loop at {speeds[design_index]:g} m/s, checked at every point')
    # Cascade separation: the depth loop at most a fifth of the slowest inner crossover, so
    # that the pitch loop (and the fin's rate limit) keeps up with what it asks.
    w_inner = min(m.crossover for _, _, _, m, _ in inner)
    outer, outer_ms = design_outer([(pt, g) for pt, _, g, _, _ in inner], design_index, act,
                                   tg, dt, max_crossover=tg.separation * w_inner, fixed=outer)
    points = []
    for (pt, model, g, m, ok), mo in zip(inner, outer_ms):
        k_dc = abs(pt.pitch_plant().response(np.array([1e-9j]))[0])
        hold = k_dc * tg.fin_reserve * act.limit
        points.append(PointDesign(pt.speed, model, pt, g, m, ok, mo, float(min(hold, 1.2))))
    pitch_limit = float(min(pitch_limit_max, min(p.pitch_hold for p in points)))
    # The reference's rate limit is min(max_rate, 0.87 U sin(pitch_limit)) (speed_margin
    # 0.87): every point holds that pitch; max_rate caps it at the fastest point's.
    max_rate = float(0.87 * points[-1].speed * math.sin(pitch_limit))
    return TuneResult(points=tuple(points), outer=outer, design_speed=speeds[design_index],
                      pitch_limit=pitch_limit, max_rate=max_rate, actuator=act, targets=tg,
                      dt=dt, noise=dict(noise or {}))


def overlay(result: TuneResult, supported: set, mode='pid') -> tuple[dict, list[str]]:
    """The controller overlay {parameter: value} and notes. ``supported`` is the set of the
    controller's parameter names: a gain schedule is written only where the controller has
    it (``inner_pid.schedule.*``); otherwise the inner gains are the most conservative point's
    (the lowest kp: the fastest speed, where the fin is most effective), and the note says so."""
    pts = result.points
    d = pts[[p.speed for p in pts].index(result.design_speed)]
    notes = []
    p = {'mode': mode, 'delta_limit': result.actuator.limit,
         'delta_rate_limit': result.actuator.rate_limit,
         'pitch_limit': round(result.pitch_limit, 4),
         'speed_scheduling': True, 'feedforward.enabled': True,
         'feedforward.speed': result.design_speed,
         'min_speed': round(0.8 * pts[0].speed, 3),
         'reference.enabled': True, 'reference.max_rate': round(result.max_rate, 4),
         'reference.speed_margin': 0.87, 'observer.enabled': True,
         # This vehicle's holdable pitch per speed point (the shipped table is the REMUS
         # 100's: left in force it would bound another vehicle's dive rate by the REMUS's).
         'reference.hold_pitch.enabled': True,
         'reference.hold_pitch.speeds': [float(x.speed) for x in pts],
         'reference.hold_pitch.pitch': [round(x.pitch_hold, 4) for x in pts],
         'outer_pid.kp': round(result.outer.kp, 5), 'outer_pid.ki': round(result.outer.ki, 5),
         'outer_pid.kd': round(result.outer.kd, 5)}
    if 'inner_pid.schedule.speeds' in supported:
        # The table acts only with the schedule switched on (it is off in the shipped file).
        p['inner_pid.schedule.enabled'] = True
        p['inner_pid.schedule.speeds'] = [float(x.speed) for x in pts]
        for k in ('kp', 'ki', 'kd'):
            p[f'inner_pid.schedule.{k}'] = [round(getattr(x.inner, k), 5) for x in pts]
        g = d.inner
    else:
        g = min((x.inner for x in pts), key=lambda x: x.kp)
        notes.append('this controller has no inner_pid.schedule: one set of inner gains '
                     "(the fastest point's, the most conservative) for every speed")
    p.update({'inner_pid.kp': round(g.kp, 5), 'inner_pid.ki': round(g.ki, 5),
              'inner_pid.kd': round(g.kd, 5),
              'inner_pid.derivative_filter': g.derivative_filter})
    n = result.noise
    if n.get('depth'):
        p['observer.depth_noise'] = round(max(n['depth'], 1e-3), 5)
    if n.get('pitch'):
        p['observer.pitch_noise'] = round(max(n['pitch'], 1e-4), 6)
    if n.get('pitch_rate'):
        p['observer.pitch_rate_noise'] = round(max(n['pitch_rate'], 1e-4), 6)
    unknown = sorted(k for k in p if k not in supported)
    if unknown:
        raise ConfigError(f'tune: the controller does not know {unknown}')
    return p, notes


def _factor_order(result: TuneResult, pt: PointDesign):
    """The gain factors to try at ``pt``, with the loop broken at the fin and both loops
    closed on the full form (fin_loop_margins) at each: for a heave-pitch fit, the stable
    ones by their maximum sensitivity, then the rest as GAIN_FACTORS lists them (the
    pitch-only margins rank them the wrong way: on the REMUS at 1.5 m/s x1.5 has the better
    pitch-only PM and Ms 10.6 on this loop, x2 has Ms 3.4); for a pitch fit, GAIN_FACTORS
    in order (the design's own gains first). Returns [(factor, gains, fin-loop margins)]."""
    act = result.actuator
    outer = OuterPath(result.outer, result.design_speed / pt.speed)
    rows = []
    for c in GAIN_FACTORS:
        g = replace(pt.inner, kp=c * pt.inner.kp, ki=c * pt.inner.ki, kd=c * pt.inner.kd)
        rows.append((c, g, fin_loop_margins(pt.linear, g, outer, act, result.dt)))
    if len(pt.linear.b) == 3:
        rows.sort(key=lambda r: (not r[2].stable, r[2].ms if r[2].stable else 0.0))
    return rows


def refine_nonlinear(result: TuneResult, values: dict, progress=None, noise=0.02,
                     criteria=None):
    """The nonlinear check of every speed point (``step_check`` on the identified model with
    the overlay ``values`` over the controller's defaults: the 10 m and 1 m steps and the
    heave disturbance), and where it misses, the point's inner gains x the next factor of
    ``_factor_order`` (a vehicle whose heave-pitch is open-loop unstable needs a minimum loop
    gain, and a rate-saturated fin lowers the effective gain: the pitch-only margins do not
    show it; the loop the vehicle closes does). Returns (values, rows): rows [(speed,
    factor, StepCheck, pitch-only inner margins at the chosen gains, fin-loop margins,
    hold fin rate)]; factor None where no factor meets it (the gains are then the first
    factor's in that order that meets the 10 m step, else the design's; ``criteria``:
    Criteria, issue9 by default).
    The hold with the depth noise ``noise`` (m std) gives the RMS fin rate
    (``hold_fin_rate``)."""
    values = dict(values)
    act = result.actuator
    rows = []
    if 'inner_pid.schedule.kp' not in values:
        return values, rows
    criteria = Criteria() if criteria is None else criteria
    what = ('10 m step' + ('' if math.isinf(criteria.overshoot_1m) else ', 1 m step')
            + ('' if math.isinf(criteria.heave_peak) else ', heave'))
    for i, pt in enumerate(result.points):
        lin = pt.linear
        chosen, check, fallback = None, None, None
        order = _factor_order(result, pt)
        for c, g, _ in order:
            trial = _with_inner(values, i, g)
            if progress:
                progress(f'nonlinear check at {pt.speed:g} m/s ({what}), inner gains x {c:g}')
            # Without sensor noise: the check looks for the overshoot and the limit cycle
            # (deterministic); the noise response is acceptance's (issue-9 targets).
            ck = step_check(lin, trial, act, result.dt, noise=0.0, criteria=criteria)
            if ck.met(criteria):
                chosen, check, values = c, ck, trial
                break
            if fallback is None and ck.met_10m(criteria.overshoot, criteria.p2p):
                fallback = (c, ck, trial)
            if c == 1.0 or check is None:
                check = ck
        pick = chosen if chosen is not None else (fallback[0] if fallback else 1.0)
        if chosen is None and fallback is not None:
            _, check, values = fallback
        _, g, fm = order[[r[0] for r in order].index(pick)]
        m = inner_margins(lin.pitch_only().pitch_plant(), g, act.time_constant, result.dt,
                          act.latency, SCHEDULE_TARGETS['rate_x'])
        rows.append([pt.speed, chosen, check, m, fm, pick])
    for row, pt in zip(rows, result.points):
        if progress:
            progress(f'hold with {noise:g} m depth noise at {pt.speed:g} m/s (fin rate)')
        row.append(hold_fin_rate(pt.linear, values, act, noise))
    return values, [tuple(r) for r in rows]


def _scaled_inner(pt, g, c, act, dt, rel):
    """The inner PID ``g`` x ``c`` (kp, ki, kd: its shape kept) at ``pt``: (gains, margins,
    corners stable) as design_inner_at returns them."""
    g = replace(g, kp=c * g.kp, ki=c * g.ki, kd=c * g.kd)
    m = inner_margins(pt.pitch_only().pitch_plant(), g, act.time_constant, dt, act.latency,
                      SCHEDULE_TARGETS['rate_x'])
    corners = [pt.pitch_only().scaled(f, d).pitch_plant() for f in (1 - rel, 1 + rel)
               for d in (1 - rel, 1 + rel)]
    ok = all(inner_margins(q, g, act.time_constant, dt, act.latency).stable for q in corners)
    full = pt.pitch_plant()
    ok = ok and (len(pt.b) == 2 or inner_margins(full, g, act.time_constant, dt).stable)
    return g, m, ok


def _with_inner(values, i, g):
    """``values`` with the schedule's point ``i`` set to the gains ``g``."""
    v = dict(values)
    for k in ('kp', 'ki', 'kd'):
        row = list(v[f'inner_pid.schedule.{k}'])
        row[i] = round(getattr(g, k), 5)
        v[f'inner_pid.schedule.{k}'] = row
    return v


def noise_bounds(result: TuneResult, values: dict, family, noise: float, progress=None):
    """The factor on the inner PID of each speed point where the hold with depth noise
    ``noise`` makes the fin move faster than ``targets.fin_rate`` (RMS): at each point, a hold
    on the identified model (``hold_fin_rate``) with the designed gains, and while it misses,
    the point's kp, ki and kd x min(HF_STEP, 0.9 target / measured) (the noise's fin rate
    grows about with the inner gain; its shape is kept: a bound on kp alone let the design
    move to a large kd / kp, whose slow pitch tracking overshot table1's 1 m step by 11 %;
    at most MAX_ATTEMPTS - 1 steps, and only while the closed loop stays stable on the
    plant, its full form and the corners; the other points and the outer loop stay as
    designed). Returns {speed: factor} for ``tune_family(inner_scale=...)``: {} when the
    schedule is not in ``values`` or every point meets it."""
    tg, act = result.targets, result.actuator
    bounds = {}
    if 'inner_pid.schedule.kp' not in values:
        return bounds
    fam = {f[0].speed: f for f in family}
    for i, pt in enumerate(result.points):
        c, trial = 1.0, values
        rel = min(0.5, max(tg.uncertainty, fam[pt.speed][2]))
        for attempt in range(MAX_ATTEMPTS):
            if progress:
                progress(f'hold with {noise:.3g} m depth noise at {pt.speed:g} m/s, inner '
                         f'gains x {c:.3g} (fin rate)')
            fr = hold_fin_rate(pt.linear, trial, act, noise)
            if fr <= tg.fin_rate or attempt == MAX_ATTEMPTS - 1:
                break
            c_new = c * min(HF_STEP, 0.9 * tg.fin_rate / fr)
            g, m, ok = _scaled_inner(pt.linear, pt.inner, c_new, act, result.dt, rel)
            if not (m.stable and ok):
                break
            c = bounds[pt.speed] = c_new
            trial = _with_inner(values, i, g)
    return bounds


# Relative uncertainty of a point scaled from another speed (the corners the design must
# hold: tune_family caps rel at 0.5).
EXTRAPOLATED_CI = 0.5
# How far a point may be scaled from the nearest identified one (factor on U).
EXTRAPOLATE_RATIO = 2.5


def extrapolate(family, speeds):
    """``family`` with points at ``speeds`` scaled (LinearPoint.at_speed) from the nearest
    identified speed, each with the relative interval EXTRAPOLATED_CI: the first design for
    the speeds where the vehicle cannot be held for the manoeuvre (a weak fin at low speed:
    identify where it can be held, tune a first controller for the rest, record there with
    it, identify again). ConfigError for a speed already identified or further than
    EXTRAPOLATE_RATIO from every identified one."""
    have = [f[0].speed for f in family]
    out = list(family)
    for u in speeds:
        if not (math.isfinite(u) and u > 0.0):
            raise ConfigError(f'tune: --extrapolate: a speed must be finite and > 0, got {u}')
        src = min(family, key=lambda f: abs(math.log(u / f[0].speed)))
        if any(abs(u - h) < 1e-9 for h in have):
            raise ConfigError(f'tune: --extrapolate: {u:g} m/s is identified already')
        ratio = max(u, src[0].speed) / min(u, src[0].speed)
        if ratio > EXTRAPOLATE_RATIO:
            raise ConfigError(f'tune: --extrapolate: {u:g} m/s is {ratio:.2g}x the nearest '
                              f'identified speed {src[0].speed:g} m/s (at most '
                              f'{EXTRAPOLATE_RATIO:g}x)')
        pt = src[0].at_speed(u)
        out.append((pt, pt.model(), EXTRAPOLATED_CI))
        have.append(u)
    return out


@dataclass(frozen=True)
class FinAuthority:
    """Whether the usable stern plane can hold the vehicle at one speed point (static, from
    the fit): ``needed`` rad of fin for the worst ``case``, against ``usable`` rad; the same
    as pitch moments per unit pitch inertia, rad/s^2 (``fin_moment`` = |M_delta_s| usable,
    ``moment`` = |M_delta_s| needed: the bags give moments / I_yy only, not N m); ``trim`` =
    the fit's c_q, rad/s^2 (None where the family has no constant term: taken as 0)."""

    speed: float
    usable: float
    fin_moment: float
    needed: float
    moment: float
    case: str
    trim: object
    # surface_departure: True / False, None where not modelled (a pitch fit: no heave row).
    departs: object = None
    depart_note: str = ''

    @property
    def ok(self) -> bool:
        # 0.1 %: the design's planned pitch uses the whole fin at its weakest point (equal
        # by construction where the fit has no trim).
        return self.needed <= self.usable * (1.0 + 1e-3) and self.departs is not False


def surface_departure(pt: LinearPoint, act: Actuator, horizon=60.0, dt=0.01):
    """(departs, note): the identified heave-pitch rows (trim and cross-flow drag included)
    started level at the surface, w = q = theta = 0, the fin driven to the usable angle
    nose-down through the actuator's rate limit and lag (the most a controller can do), the
    surface holding the heave while the vehicle presses up against it (depth 0, z_dot >= 0:
    w set so that the depth row gives z_dot = 0). Departs: 0.5 m deep, nose down, before the
    pitch runs nose-up past 0.8 rad. At low speed the Munk moment of the surface-held heave
    (M_w U theta) can beat the fin once the trim has lifted the nose during the fin's travel:
    the static balance at theta = 0 does not see that. (None, why) for a pitch fit. Not
    modelled: wave-making, the hull leaving the water, a fin stall the data did not reach."""
    if len(pt.b) != 3:
        return None, 'a pitch fit has no heave row: the surface start is not modelled'
    c_w, c_q = pt.trim if pt.trim else (0.0, 0.0)
    z_ww, z_qq, m_ww, m_qq = pt.drag if pt.drag else (0.0, 0.0, 0.0, 0.0)
    sign = -math.copysign(1.0, float(pt.b[1]))    # the fin that pitches the nose down
    lag = 1.0 - math.exp(-dt / act.time_constant) if act.time_constant > 0.0 else 1.0
    x, z, d, cmd = np.zeros(3), 0.0, 0.0, 0.0
    for k in range(int(horizon / dt)):
        cmd = min(cmd + act.rate_limit * dt, act.limit)
        d += (cmd - d) * lag
        w, q, _ = x
        xd = pt.a @ x + pt.b * (sign * d)
        xd[0] += z_ww * w * abs(w) + z_qq * q * abs(q) + c_w
        xd[1] += m_ww * w * abs(w) + m_qq * q * abs(q) + c_q
        x = x + dt * xd
        zd = float(pt.depth_row @ x)
        z += dt * zd
        if z <= 0.0:
            z = 0.0
            if zd < 0.0:
                x[0] -= zd / pt.depth_row[0]
        if x[2] > 0.8:
            return False, (f'from the surface the nose runs up past 0.8 rad after '
                           f'{(k + 1) * dt:.3g} s with the fin at {act.limit:g} rad nose-down')
        if z >= 0.5 and x[2] < 0.0:
            return True, f'leaves the surface nose-down in {(k + 1) * dt:.3g} s'
    return False, f'still at {z:.2g} m after {horizon:g} s with the fin at {act.limit:g} rad'


def fin_authority(pt: LinearPoint, usable: float, pitch: float,
                  act: Actuator = None) -> FinAuthority:
    """The fin angle the identified rows need, at q = 0, to balance the pitch moment: leaving
    the surface level (w = q = theta = 0, the surface holding the heave: the trim c_q
    alone), holding depth level (depth row 0; heave-pitch fit), and a steady dive and climb at
    the planned pitch +-``pitch`` (heave and pitch rows balanced, cross-flow drag included);
    the worst case against ``usable`` = min(--limit, --stall-angle). Static only (no
    transient reserve), and linear in the fin: a fin that loses lift below ``usable`` and the
    data did not reach is not seen (hence --stall-angle). With ``act`` (limit = ``usable``),
    also surface_departure (a heave-pitch fit)."""
    from scipy.optimize import brentq
    heave = len(pt.b) == 3
    r = 1 if heave else 0
    m_d = float(pt.b[r])
    trim = tuple(pt.trim) if pt.trim else ((0.0, 0.0) if heave else (0.0,))
    c_q = trim[-1]
    z_ww, _, m_ww, _ = pt.drag if pt.drag else (0.0, 0.0, 0.0, 0.0)

    def fin(w, th):     # the fin angle that zeroes q_dot at (w, q = 0, theta)
        m = c_q + float(pt.a[r, -1]) * th
        if heave:
            m += float(pt.a[1, 0]) * w + m_ww * w * abs(w)
        return -m / m_d

    def heave_residual(w, th):
        return (float(pt.a[0, 0]) * w + z_ww * w * abs(w) + float(pt.a[0, 2]) * th
                + float(pt.b[0]) * fin(w, th) + trim[0])

    def root(f, lo, hi):
        return brentq(f, lo, hi) if f(lo) * f(hi) < 0.0 else None
    cases = [('leaving the surface level (w = q = theta = 0)', fin(0.0, 0.0))]
    span = 10.0 * max(1.0, pt.speed)
    for name, th in ((f'a steady dive at pitch {-pitch:+.3g} rad', -pitch),
                     (f'a steady climb at pitch {pitch:+.3g} rad', pitch)):
        w = root(lambda v: heave_residual(v, th), -span, span) if heave else 0.0
        cases.append((name, fin(w, th) if w is not None else math.inf))
    if heave and abs(pt.depth_row[0]) > 0.0:
        k = -pt.depth_row[2] / pt.depth_row[0]      # level: w = k theta
        th = root(lambda t: heave_residual(k * t, t), -1.2, 1.2)
        cases.append(('holding depth level', fin(k * th, th) if th is not None else math.inf))
    case, d = max(cases, key=lambda c: abs(c[1]))
    departs, note = surface_departure(pt, act) if act is not None else (None, 'not run')
    return FinAuthority(pt.speed, float(usable), abs(m_d) * float(usable), abs(d),
                        abs(m_d) * abs(d), case, c_q if pt.trim else None, departs, note)


def load_family(path):
    """[(LinearPoint, PlantModel, relative_ci)] and the noise levels of a ``family.yaml``."""
    import yaml
    try:
        with open(path) as f:
            doc = yaml.safe_load(f)
    except (OSError, yaml.YAMLError) as e:
        raise ConfigError(f'{path}: {e}') from None
    fam = doc.get('family') if isinstance(doc, dict) else None
    if not isinstance(fam, list) or not fam:
        raise ConfigError(f'{path}: no "family" list (write it with identify)')
    out, noise = [], {}
    for i, e in enumerate(fam):
        try:
            m = e['model']
            model = PlantModel(a_q=float(m['a_q']), a_theta=float(m['a_theta']),
                               b_delta=float(m['b_delta']), a_z=float(m['a_z']),
                               inertia=float(m.get('inertia', 8.33)),
                               name=f'identified@{float(e["speed"]):g}')
            lin = e.get('linear')
            if lin:
                co = e.get('coefficients') or {}
                drag = (tuple(float(co[k][0]) for k in ('Z_ww', 'Z_qq', 'M_ww', 'M_qq'))
                        if len(lin['B']) == 3 and all(k in co for k in
                                                       ('Z_ww', 'Z_qq', 'M_ww', 'M_qq'))
                        else ())
                pt = LinearPoint(float(e['speed']), np.array(lin['A'], float),
                                 np.array(lin['B'], float), np.array(lin['depth_row'], float),
                                 drag)
            else:
                pt = LinearPoint.from_model(float(e['speed']), model)
            co = e.get('coefficients') or {}
            names = ('c_w', 'c_q') if len(pt.b) == 3 else ('c_q',)
            if all(k in co for k in names):
                pt = replace(pt, trim=tuple(float(co[k][0]) for k in names))
            out.append((pt, model, float(e.get('relative_ci', 0.0))))
        except (KeyError, TypeError, ValueError) as err:
            raise ConfigError(f'{path}: family[{i}]: {err}') from None
        for k, v in (e.get('noise') or {}).items():
            noise[k] = max(noise.get(k, 0.0), float(v))
    return out, noise


def _arg_float(low, high):
    import argparse

    def parse(text):
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'not a number: {text!r}') from None
        if not (math.isfinite(v) and low <= v <= high):
            raise argparse.ArgumentTypeError(f'must be in [{low}, {high}], got {text}')
        return v
    return parse


def _arg_speeds(text):
    import argparse
    try:
        v = [float(x) for x in text.split(',') if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a list of speeds: {text!r}') from None
    if not v or not all(math.isfinite(x) and 0.05 <= x <= 20.0 for x in v):
        raise argparse.ArgumentTypeError(f'speeds must be in [0.05, 20] m/s, got {text}')
    return v


def main(argv=None):
    """tune: the scheduled autopilot for an identified family, as a controller overlay."""
    import argparse
    import os
    import sys
    import time

    import yaml

    from auv_depth_control.parameters.controller import CONTROLLER_PARAMS
    argv = sys.argv[1:] if argv is None else argv
    p = argparse.ArgumentParser(
        prog='tune', description='Design the scheduled depth autopilot for the models '
        '`identify` wrote (family.yaml) and the stated actuator; writes a parameter overlay '
        'for depth_controller (use it over config/autopilot.yaml) and the margins table.')
    p.add_argument('family', help='family.yaml written by identify')
    p.add_argument('--out', required=True, help='overlay YAML to write')
    p.add_argument('--limit', type=_arg_float(0.01, 1.5), default=0.4,
                   help='stern-plane limit, rad')
    p.add_argument('--stall-angle', type=_arg_float(0.01, 1.5), default=None,
                   help="the fin's stall angle, rad, where it is known (a tank test, the "
                   "foil's data): the usable stern-plane angle is then the smaller of it and "
                   "--limit (the design, the pitch it holds and the overlay's delta_limit): "
                   'past the stall the fin loses lift, which neither the manoeuvre nor the '
                   "linear fin of the checks sees")
    p.add_argument('--rate-limit', type=_arg_float(0.01, 20.0), default=0.5,
                   help='stern-plane rate limit, rad/s')
    p.add_argument('--lag', type=_arg_float(0.0, 2.0), default=0.1, help='actuator lag, s')
    p.add_argument('--latency', type=_arg_float(0.0, 2.0), default=0.08,
                   help='transport delay budget of the command, s')
    p.add_argument('--rate', type=_arg_float(1.0, 1000.0), default=50.0,
                   help='control rate, Hz')
    p.add_argument('--mode', choices=('pid', 'fuzzy'), default='pid')
    p.add_argument('--extrapolate', type=_arg_speeds, default=[], metavar='U[,U...]',
                   help='also design for these speeds, m/s, from the nearest identified point '
                   'scaled by U and U^2 with wide intervals: a first controller for speeds '
                   'where the vehicle cannot yet be held for the manoeuvre (record there with '
                   'it, then identify again)')
    p.add_argument('--criteria', choices=('issue9', 'issue13'), default='issue9',
                   help="the nonlinear check's targets: issue9 (10 m and 1 m steps <= 2 %% "
                   'overshoot, hold p2p <= 0.03 m, heave 0.1 m/s peak <= 0.2 m) or issue13 '
                   '(the 10 m step only, as the REMUS table)')
    args = p.parse_args(argv)
    out_dir = os.path.dirname(os.path.abspath(args.out))
    if not os.path.isdir(out_dir):
        print(f'tune: --out: the directory {out_dir} does not exist', file=sys.stderr)
        return 2
    t0 = time.monotonic()

    def say(text):
        print(f'tune: {text} ({time.monotonic() - t0:.1f} s)', file=sys.stderr, flush=True)
    try:
        family, noise = load_family(args.family)
        if args.extrapolate:
            family = extrapolate(family, args.extrapolate)
        limit = args.limit if args.stall_angle is None else min(args.limit, args.stall_angle)
        act = Actuator(limit=limit, rate_limit=args.rate_limit,
                       time_constant=args.lag, latency=args.latency)
        tg = Targets()
        depth_noise = float(noise.get('depth') or 0.02)
        names = {s.name for s in CONTROLLER_PARAMS}
        res = tune_family(family, act, tg, 1.0 / args.rate, noise, progress=say)
        values, notes = overlay(res, names, args.mode)
        try:
            scale = noise_bounds(res, values, family, depth_noise, say)
            if scale:
                say(f'the hold moved the fin faster than {tg.fin_rate} rad/s at '
                    f'{sorted(scale)} m/s: the inner gains lowered there')
                # The outer loop kept: a lower inner kp then lowers the noise's path.
                res = tune_family(family, act, tg, 1.0 / args.rate, noise, progress=say,
                                  inner_scale=scale, outer=res.outer)
                values, notes = overlay(res, names, args.mode)
            values, checks = refine_nonlinear(res, values, say, depth_noise,
                                              Criteria.named(args.criteria))
        except ImportError as e:   # a vehicle-only install: no simulator to step
            checks = []
            notes.append(f'the nonlinear step and hold checks did not run ({e}): verify the '
                         'overlay in simulation before a vehicle uses it')
    except ConfigError as e:
        print(f'tune: {e}', file=sys.stderr)
        return 2
    if args.stall_angle is not None and args.stall_angle < args.limit:
        notes.append(f'the stern plane is limited to its stall angle {args.stall_angle:g} rad '
                     f'(--limit {args.limit:g})')
    if args.extrapolate:
        notes.append(f'speed points {sorted(args.extrapolate)} m/s are scaled (U, U^2) from '
                     'the identified ones, not identified: a first controller to record the '
                     'manoeuvre with there; identify those bags and tune again')
    table = res.table()
    missed = [pt.speed for pt in res.points if not pt.met(res.targets)]
    if checks:
        table += ['', '| U m/s | inner gains x | 10 m step overshoot % | 1 m step overshoot % '
                  '| heave peak m | hold p2p m | max pitch rad | inner PM deg | GM dB | DM s '
                  '(pitch only, at these gains) | fin loop, both loops closed: stable | PM deg '
                  '| GM dB | DM s | Ms | step check | hold fin rate rad/s '
                  f'({depth_noise:.3g} m noise) |', '|' + '---|' * 17]
        for u, c, ch, m, fm, pick, fr in checks:
            table.append(f'| {u:g} | {pick:g}{"" if c is not None else " (missed)"} | '
                         f'{ch.overshoot:.2f} | '
                         f'{ch.overshoot_1m:.2f} | {ch.heave_peak:.3f} | '
                         f'{ch.hold_p2p:.3f} | {ch.max_pitch:.3f} | {m.phase_margin_deg:.1f} | '
                         f'{m.gain_margin_db:.1f} | {m.delay_margin_s:.3f} | '
                         f'{"yes" if fm.stable else "NO"} | {fm.phase_margin_deg:.1f} | '
                         f'{fm.gain_margin_db:.1f}{" (down)" if fm.gain_margin_down else ""} | '
                         f'{fm.delay_margin_s:.3f} | {fm.ms:.2f} | '
                         f'{"met" if c is not None else "MISSED"} | {fr:.3f}'
                         f'{"" if fr <= res.targets.fin_rate else " MISSED"} |')
        missed_nl = [u for u, c, _, _, _, _, fr in checks
                     if c is None or not fr <= res.targets.fin_rate]
        if missed_nl:
            print(f'tune: the nonlinear step or hold check MISSED at {missed_nl} m/s',
                  file=sys.stderr)
        tg = res.targets

        def ok(mm):
            return (mm.stable and mm.phase_margin_deg >= tg.pm - 0.05
                    and mm.gain_margin_db >= tg.gm - 0.05 and mm.delay_margin_s >= tg.dm - 1e-3)
        # A pitch fit: the inner margins at raised gains (the design's own are in the first
        # table). A heave-pitch fit: the loop the vehicle closes (broken at the fin, both
        # loops closed, the full form), at the chosen gains.
        heave = {pt.speed for pt in res.points if len(pt.linear.b) == 3}
        raised = [u for u, c, _, m, fm, pick, _ in checks
                  if (u in heave and not ok(fm))
                  or (u not in heave and pick != 1.0 and not ok(m))]
        if raised:
            print(f'tune: at {raised} m/s the gains the nonlinear checks need miss the margins '
                  'with the latency budget (second table: the fin loop with both loops closed '
                  'for a heave-pitch fit)', file=sys.stderr)
        missed = sorted(set(missed) | set(missed_nl) | set(raised))
    auth = [fin_authority(pt.linear, act.limit, res.pitch_limit, act) for pt in res.points]
    table += ['', '| U m/s | fin authority (static, from the fit): usable fin rad | its moment '
              'rad/s^2 (per unit I_yy) | trim c_q rad/s^2 | fin needed rad | moment needed '
              'rad/s^2 | worst case | from the surface, full fin | holds |', '|' + '---|' * 9]
    for a in auth:
        table.append(f'| {a.speed:g} | {a.usable:.4g} | {a.fin_moment:.4g} | '
                     f'{"none in the fit" if a.trim is None else f"{a.trim:+.4g}"} | '
                     f'{a.needed:.4g} | {a.moment:.4g} | {a.case} | {a.depart_note} | '
                     f'{"yes" if a.ok else "NO: MISSED"} |')
    for a in auth:
        if a.departs is False:
            print(f'tune: WARN: at {a.speed:g} m/s the usable fin ({a.usable:.4g} rad) cannot '
                  f'take the vehicle down from the surface on the fit: {a.depart_note}',
                  file=sys.stderr)
        if not a.needed <= a.usable * (1.0 + 1e-3):
            print(f'tune: WARN: at {a.speed:g} m/s the usable fin ({a.usable:.4g} rad, '
                  f'{a.fin_moment:.4g} rad/s^2) cannot hold the vehicle: {a.case} needs '
                  f'{a.needed:.4g} rad ({a.moment:.4g} rad/s^2; the trim c_q of the fit '
                  f'{0.0 if a.trim is None else a.trim:+.4g} rad/s^2)', file=sys.stderr)
    missed = sorted(set(missed) | {a.speed for a in auth if not a.ok})
    head = (f'# Tuned by `tune {os.path.basename(args.family)}`: actuator {act.limit} rad, '
            f'{act.rate_limit} rad/s, lag {act.time_constant} s, latency budget '
            f'{act.latency} s; design speed {res.design_speed:g} m/s\n'
            '# Margins per speed point (inner: PM >= 45 deg, GM >= 8 dB, DM >= 0.15 s beyond '
            'lag and latency):\n' + ''.join(f'#   {r}\n' for r in table)
            + ''.join(f'# NOTE: {n}\n' for n in notes))
    with open(args.out, 'w') as f:
        f.write(head)
        yaml.safe_dump({'depth_controller': {'ros__parameters': values}}, f, sort_keys=False)
    print('\n'.join(table))
    for n in notes:
        print(f'note: {n}')
    if missed:
        print(f'tune: margins MISSED at {missed} m/s (see the table)', file=sys.stderr)
    say(f'wrote {args.out}')
    return 1 if missed else 0


if __name__ == '__main__':
    import sys
    sys.exit(main())
