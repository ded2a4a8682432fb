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

from dataclasses import dataclass
import math

import numpy as np

from auv_depth_control.design import (
    design_inner,
    FIXED_GAINS,
    inner_margins,
    margins,
    PitchPlant,
    SCHEDULE_TARGETS,
    VEHICLE_MODELS,
)
from auv_depth_control.exceptions import ConfigError
from auv_depth_control.model import PlantModel
from auv_depth_control.pid import PidGains

__all__ = ['Actuator', 'Targets', 'LinearPoint', 'PointDesign', 'TuneResult', 'tune_family',
           'overlay', 'load_family', 'main']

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
    fin_reserve: float = 0.5    # fraction of delta_limit a steady pitch may use
    separation: float = 0.2     # outer crossover <= this x the slowest inner crossover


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
        return LinearPoint(self.speed, a, self.b * fin, self.depth_row, self.drag)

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
        s = 1j * w
        n = len(self.b)
        m = s[:, None, None] * np.eye(n)[None] - self.a[None]
        x = np.linalg.solve(m, np.broadcast_to(self.b, (len(w), n))[..., None])[..., 0]
        return x[:, -1], (x @ self.depth_row) / s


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


def design_inner_at(pt: LinearPoint, act: Actuator, tg: Targets, dt=0.02, rel=0.2, seed=1):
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


def design_outer(points, design_index, act, tg, dt=0.02, max_crossover=math.inf):
    """Outer PD+I at the design speed, margins checked at every speed point (scheduled: the
    controller scales its output by U_d / U): the highest worst-case crossover on a grid of
    (kp, kd), ki = kp w_c / 8. ``points``: [(LinearPoint, inner gains)]."""
    u_d = points[design_index][0].speed
    s = 1j * W
    parts = []
    for pt, g in points:
        lo, cap, g_z = _inner_fr(pt.pitch_only(), g, act.time_constant,
                                 0.5 * dt + act.latency)
        # z per unit of outer output: theta_ref = -v (U_d / U) -> -C A P -> fin -> z.
        parts.append((u_d / pt.speed) * g_z * cap / (1.0 + lo))

    def loops(kp, ki, kd):
        c = kp + ki / s + kd * s
        return [margins(c * z, W) for z in parts]

    best = None
    for kp in np.geomspace(0.01, 1.5, 24):
        for kd_ratio in (0.5, 1.0, 2.0, 4.0):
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
    """A 10 m depth step on the identified model (the fitted dynamics with their cross-flow
    drag, the stated actuator: limit, rate limit, lag, latency; depth noise), the controller
    of the overlay closing the loop: what the linear margins cannot see (rate saturation on a
    vehicle whose heave-pitch is open-loop unstable)."""

    overshoot: float       # %, of the true depth over the step
    hold_p2p: float        # m, true depth peak-to-peak over the last 40 s (limit cycle)
    max_pitch: float       # rad

    def met(self, overshoot=2.0, p2p=0.03) -> bool:
        return bool(math.isfinite(self.overshoot) and self.overshoot <= overshoot
                    and self.hold_p2p <= p2p)


def step_check(pt: LinearPoint, values: dict, act: Actuator, dt=0.02, noise=0.02,
               duration=120.0, step=10.0, seed=7) -> StepCheck:
    """Run the controller parameters ``values`` on ``pt`` (module docstring of StepCheck),
    through the simulator's closed loop of the nodes: the ``identified_step`` entry point of
    the ``design.VEHICLE_MODELS`` group (auv_plant_sim's ``studies.simulate``), so that the
    check steps the one plant and the one controller the nodes run. ImportError without it
    (a vehicle-only install: ``refine_nonlinear`` then says the check did not run)."""
    from importlib.metadata import entry_points
    found = [e for e in entry_points(group=VEHICLE_MODELS) if e.name == 'identified_step']
    if not found:
        raise ImportError(f'no {VEHICLE_MODELS} entry point named identified_step '
                          '(auv_plant_sim provides it)')
    from auv_depth_control.parameters.controller import CONTROLLER_PARAMS
    names = {sp.name for sp in CONTROLLER_PARAMS}
    t, z, theta = found[0].load()(
        pt.a, pt.b, pt.depth_row, pt.speed, pt.drag or (0.0, 0.0, 0.0, 0.0),
        {k: v for k, v in values.items() if k in names},
        {'limit': act.limit, 'rate_limit': act.rate_limit,
         'time_constant': act.time_constant, 'delay': act.latency},
        noise, duration, step, seed)
    z = np.asarray(z, float)
    if not np.all(np.isfinite(z)):
        return StepCheck(math.inf, math.inf, math.inf)
    z0 = float(z[0])
    tail = z[np.asarray(t) >= float(t[-1]) - 40.0]
    return StepCheck(float(100.0 * max(0.0, z.max() - (z0 + step)) / step),
                     float(tail.max() - tail.min()), float(np.max(np.abs(theta))))


# The gain factors the nonlinear check tries on a point's linear design, in order.
GAIN_FACTORS = (1.0, 1.5, 2.0, 2.5, 3.0, 4.0)


def tune_family(family, act: Actuator = Actuator(), tg: Targets = Targets(), dt=0.02,
                noise=None, pitch_limit_max=0.31, progress=None):
    """Design the scheduled autopilot for ``family`` [(LinearPoint, PlantModel, rel_ci)]:
    the small-signal model of each speed point, its structured form, and the largest
    relative 95 % interval of its pitch coefficients (the corners are at max(uncertainty,
    rel_ci), at most 0.5)."""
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
        inner.append((pt, model) + design_inner_at(pt, act, tg, dt, rel))
    design_index = len(family) // 2
    if progress:
        progress(f'outer loop at {speeds[design_index]:g} m/s, checked at every point')
    # Cascade separation: the depth loop at most a fifth of the slowest inner crossover, so
    # that the pitch loop (and the fin's rate limit) keeps up with what it asks.
    w_inner = min(m.crossover for _, _, _, m, _ in inner)
    outer, outer_ms = design_outer([(pt, g) for pt, _, g, _, _ in inner], design_index, act,
                                   tg, dt, max_crossover=tg.separation * w_inner)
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


def refine_nonlinear(result: TuneResult, values: dict, progress=None):
    """The nonlinear check of every speed point (``step_check`` on the identified model with
    the overlay ``values`` over the controller's defaults), and where it misses, the point's
    inner gains raised by the first of ``GAIN_FACTORS`` that meets it (a vehicle whose
    heave-pitch is open-loop unstable needs a minimum loop gain, and a rate-saturated fin
    lowers the effective gain: the linear margins do not show it). Returns (values, rows):
    rows [(speed, factor, StepCheck, inner margins at the chosen gains)]; factor None where
    no factor meets it (the gains stay as designed)."""
    values = dict(values)
    act = result.actuator
    rows = []
    if 'inner_pid.schedule.kp' not in values:
        return values, rows
    for i, pt in enumerate(result.points):
        lin = pt.linear
        chosen, check = None, None
        for c in GAIN_FACTORS:
            trial = dict(values)
            for k in ('kp', 'ki', 'kd'):
                g = list(trial[f'inner_pid.schedule.{k}'])
                g[i] = round(c * getattr(pt.inner, k), 5)
                trial[f'inner_pid.schedule.{k}'] = g
            if progress:
                progress(f'nonlinear step check at {pt.speed:g} m/s, inner gains x {c:g}')
            # Without sensor noise: the check looks for the overshoot and the limit cycle
            # (deterministic); the noise response is acceptance's (issue-9 targets).
            check = step_check(lin, trial, act, result.dt, noise=0.0)
            if check.met():
                chosen, values = c, trial
                break
        g = pt.inner if chosen is None else PidGains(
            kp=chosen * pt.inner.kp, ki=chosen * pt.inner.ki, kd=chosen * pt.inner.kd,
            derivative_filter=pt.inner.derivative_filter, name='inner_pid')
        m = inner_margins(lin.pitch_only().pitch_plant(), g, act.time_constant, result.dt,
                          act.latency, SCHEDULE_TARGETS['rate_x'])
        rows.append((pt.speed, chosen, check, m))
    return values, rows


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
    p.add_argument('--rate-limit', type=_arg_float(0.01, 20.0), default=0.5,
                   help='stern-plane rate limit, rad/s')
    p.add_argument('--lag', type=_arg_float(0.0, 2.0), default=0.1, help='actuator lag, s')
    p.add_argument('--latency', type=_arg_float(0.0, 2.0), default=0.08,
                   help='transport delay budget of the command, s')
    p.add_argument('--rate', type=_arg_float(1.0, 1000.0), default=50.0,
                   help='control rate, Hz')
    p.add_argument('--mode', choices=('pid', 'fuzzy'), default='pid')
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
        act = Actuator(limit=args.limit, rate_limit=args.rate_limit,
                       time_constant=args.lag, latency=args.latency)
        res = tune_family(family, act, Targets(), 1.0 / args.rate, noise, progress=say)
        values, notes = overlay(res, {s.name for s in CONTROLLER_PARAMS}, args.mode)
        try:
            values, checks = refine_nonlinear(res, values, progress=say)
        except ImportError as e:   # a vehicle-only install: no simulator to step
            checks = []
            notes.append(f'the nonlinear step check did not run ({e}): verify the overlay '
                         'in simulation before a vehicle uses it')
    except ConfigError as e:
        print(f'tune: {e}', file=sys.stderr)
        return 2
    table = res.table()
    missed = [pt.speed for pt in res.points if not pt.met(res.targets)]
    if checks:
        table += ['', '| U m/s | inner gains x | 10 m step overshoot % | hold p2p m | max pitch '
                  'rad | inner PM deg | GM dB | DM s (at these gains) | step check |',
                  '|' + '---|' * 9]
        for u, c, ch, m in checks:
            table.append(f'| {u:g} | {"-" if c is None else f"{c:g}"} | {ch.overshoot:.2f} | '
                         f'{ch.hold_p2p:.3f} | {ch.max_pitch:.3f} | {m.phase_margin_deg:.1f} | '
                         f'{m.gain_margin_db:.1f} | {m.delay_margin_s:.3f} | '
                         f'{"met" if c is not None else "MISSED"} |')
        missed_nl = [u for u, c, _, _ in checks if c is None]
        if missed_nl:
            print(f'tune: the nonlinear step check MISSED at {missed_nl} m/s', file=sys.stderr)
        tg = res.targets
        raised = [u for u, c, _, m in checks if c not in (None, 1.0) and not (
            m.stable and m.phase_margin_deg >= tg.pm - 0.05 and m.gain_margin_db >= tg.gm - 0.05
            and m.delay_margin_s >= tg.dm - 1e-3)]
        if raised:
            print(f'tune: at {raised} m/s the gains the nonlinear check needs miss the linear '
                  'margins with the latency budget (second table)', file=sys.stderr)
        missed = sorted(set(missed) | set(missed_nl) | set(raised))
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
