"""Many paper-form closed loops at once: ``run_scenario``'s arithmetic on numpy arrays.

The claims and sensitivity studies (``claims``, ``sensitivity``) run hundreds of variants of
the paper's loop (other fuzzy scaling gains, other leads, other references, the two PID
forms). ``run_batch`` steps them together, one array element per case, operation for operation
as ``scenarios.run_scenario`` steps ``DepthPlanePlant`` and ``DualLoopController`` (its
non-vehicle ``update`` path: ``Pid.update``, ``LeadCompensator``, ``MamdaniController.many``,
``_finish``); ``test_batch.py`` holds the two equal to 1e-9 on every paper scenario and mode.

What it computes (``batchable`` says whether a case qualifies, else ``run_scenario`` runs
it): a linear plant with the ideal actuator and no sensor noise; an output-depth disturbance
only; the controller without observer, reference model, speed scheduling, fuzzy integral or
rate limit (the paper's form). Per case: the mode, every gain, the lead, the PID forms, the
limits, the plant model and the setpoint may differ.
"""

from dataclasses import dataclass
import math

import numpy as np
from scipy.linalg import expm

from auv_depth_control.fuzzy import MamdaniController
from auv_depth_control.lead import LeadCompensator
from auv_depth_control.setpoint import SetpointGenerator
from auv_plant_sim.remus import NONLINEAR_MODELS
from auv_plant_sim.simulator import ActuatorConfig, NoiseConfig

__all__ = ['Case', 'FuzzyTable', 'batchable', 'prepare_tables', 'run_batch', 'series']

TABLE_STEP = 0.01    # grid step of FuzzyTable on both input universes (scaled units)


@dataclass(frozen=True)
class Case:
    """One closed loop: scenario (scenarios.Scenario), DualLoopConfig and linear PlantModel."""
    scenario: object
    config: object
    model: object


def batchable(case, actuator=ActuatorConfig(), noise=NoiseConfig()):
    """Whether ``run_batch`` computes ``case`` exactly as ``run_scenario`` would."""
    c, d = case.config, case.scenario.disturbance
    return (not isinstance(case.model, NONLINEAR_MODELS) and actuator == ActuatorConfig()
            and noise == NoiseConfig() and not c.observer.enabled
            and not c.reference.enabled and not c.speed_scheduling
            and c.fuzzy_integral_gain == 0.0 and c.delta_rate_limit == 0.0
            and d.pitch_moment == 0.0 and d.heave_rate == 0.0 and d.speed_scale == 1.0)


class FuzzyTable:
    """A Mamdani engine's output on a grid of its two (scaled) input universes, read back by
    bilinear interpolation: about ten array operations a step instead of the exact engine's
    sixty. Exact on the grid nodes, within ``max_error()`` (measured on the cell centres)
    elsewhere; inputs are clipped to the universes as the engine clips them."""

    _cache = {}

    def __init__(self, engine, step=TABLE_STEP):
        (self.lo1, hi1), (self.lo2, hi2) = engine.input1.universe, engine.input2.universe
        self.n1 = int(math.ceil((hi1 - self.lo1) / step)) + 1
        self.n2 = int(math.ceil((hi2 - self.lo2) / step)) + 1
        self.h1, self.h2 = (hi1 - self.lo1) / (self.n1 - 1), (hi2 - self.lo2) / (self.n2 - 1)
        self.hi1, self.hi2 = hi1, hi2
        g1 = self.lo1 + self.h1 * np.arange(self.n1)
        g2 = self.lo2 + self.h2 * np.arange(self.n2)
        self.f = engine.many(g1[:, None], g2[None, :]).ravel()
        self.engine = engine

    def max_error(self):
        """The largest |table - engine| over the cell centres (where bilinear errs most)."""
        c1 = self.lo1 + self.h1 * (np.arange(self.n1 - 1) + 0.5)
        c2 = self.lo2 + self.h2 * (np.arange(self.n2 - 1) + 0.5)
        exact = self.engine.many(c1[:, None], c2[None, :]).ravel()
        return float(np.max(np.abs(self(np.repeat(c1, len(c2)), np.tile(c2, len(c1)))
                                   - exact)))

    @classmethod
    def of(cls, engine, key):
        if key not in cls._cache:
            cls._cache[key] = cls(engine)
        return cls._cache[key]

    def __call__(self, x1, x2):
        u = (np.minimum(np.maximum(x1, self.lo1), self.hi1) - self.lo1) / self.h1
        v = (np.minimum(np.maximum(x2, self.lo2), self.hi2) - self.lo2) / self.h2
        i = np.minimum(u.astype(np.intp), self.n1 - 2)
        j = np.minimum(v.astype(np.intp), self.n2 - 2)
        u, v = u - i, v - j
        k = i * self.n2 + j
        f = self.f
        return ((1.0 - u) * ((1.0 - v) * f[k] + v * f[k + 1])
                + u * ((1.0 - v) * f[k + self.n2] + v * f[k + self.n2 + 1]))


def _engine_key(cfg):
    return (repr(cfg.fuzzy), cfg.default_output)


def prepare_tables(cases):
    """Build the FuzzyTable of every distinct rule base of ``cases`` (e.g. before forking)."""
    for c in cases:
        if c.config.mode != 'pid':
            FuzzyTable.of(c.config.fuzzy_engine, _engine_key(c.config))


def _arr(cases, f, dtype=float):
    return np.array([f(c) for c in cases], dtype)


def _setpoints(cases, n, dt):
    """(n, m) reference and rate, one generator per distinct setpoint configuration."""
    ref, rate = np.empty((n, len(cases))), np.empty((n, len(cases)))
    done = {}
    for i, c in enumerate(cases):
        key = c.scenario.setpoint
        if key not in done:
            gen = SetpointGenerator(key)
            done[key] = np.array([gen.sample(k * dt)[:2] for k in range(n)])
        ref[:, i], rate[:, i] = done[key][:, 0], done[key][:, 1]
    return ref, rate


class _PidArrays:
    """``Pid`` state and gains for all cases (``Pid.update`` without ``_pending``)."""

    def __init__(self, gains, lo, hi):
        self.kp, self.ki, self.kd = (np.array([getattr(g, k) for g in gains])
                                     for k in ('kp', 'ki', 'kd'))
        self.tf = np.array([g.derivative_filter for g in gains])
        self.track = np.array([g.effective_tracking_time for g in gains])
        self.on_error = np.array([g.derivative_on == 'error' for g in gains])
        aw = [g.anti_windup for g in gains]
        self.back = np.array([a == 'back_calculation' for a in aw]) & (self.ki > 0.0)
        self.clamp = np.array([a == 'clamp' for a in aw])
        self.lo, self.hi = lo, hi
        m = len(gains)
        self.i, self.d = np.zeros(m), np.zeros(m)
        self.y_prev = self.e_prev = None

    def update(self, sp, y, dt):
        e = sp - y
        tf, kd = self.tf, self.kd
        if self.y_prev is None:
            self.d = np.zeros(len(e))
        else:
            d_err = (tf * self.d + kd * (e - self.e_prev)) / (tf + dt)
            d_meas = (tf * self.d - kd * (y - self.y_prev)) / (tf + dt)
            self.d = np.where(kd > 0.0, np.where(self.on_error, d_err, d_meas), 0.0)
        self.y_prev, self.e_prev = y, e
        u = self.kp * e + self.i + self.d
        lo, hi = self.lo, self.hi
        u_sat = np.where(u < lo, lo, np.where(u > hi, hi, u))
        sat = u_sat != u
        grow = self.ki * e * dt
        track = np.minimum(1.0, dt / self.track)
        pushing = ((u > hi) & (e > 0.0)) | ((u < lo) & (e < 0.0))
        i = np.where(self.back, self.i + (grow + (u_sat - u) * track),
                     np.where(self.clamp & pushing, self.i, self.i + grow))
        i = np.where((self.ki == 0.0) & ~sat, i - i * track, i)
        self.i = i
        return u_sat, sat, u


def run_batch(cases, control_rate=50.0, exact=True):
    """Step all ``cases`` (each ``batchable``) together; returns a dict of (steps, cases)
    arrays: t (steps,), depth_setpoint, depth (measured), depth_true, delta_s, pitch, and
    ``steps`` (cases,), each case's own number of steps. Cases of different durations run
    together to the longest; a case's rows past its own end are not part of it (``series``
    cuts them off; every case's arithmetic is elementwise, so it is the same alone or in any
    batch). ``exact``: the exact fuzzy engine; False reads it from a ``FuzzyTable`` (several
    times faster; the metrics then agree with run_scenario's to a sample, see
    test_batch.py); a sequence of booleans chooses per case."""
    if not cases:
        raise ValueError('run_batch: no cases')
    for c in cases:
        if not batchable(c):
            raise ValueError(f'run_batch: {c.scenario.name}: not in the batch form')
    m = len(cases)
    exacts = [bool(exact)] * m if isinstance(exact, (bool, np.bool_)) else \
        [bool(e) for e in exact]
    if len(exacts) != m:
        raise ValueError(f'run_batch: {len(exacts)} exact flags for {m} cases')
    dt = 1.0 / control_rate
    steps = np.array([int(round(c.scenario.duration * control_rate)) + 1 for c in cases])
    n = int(steps.max())
    cfgs = [c.config for c in cases]
    # -- plant (DepthPlanePlant with the ideal actuator): exact ZOH per distinct model
    mats = {}
    for c in cases:
        if c.model not in mats:
            a, b = c.model.matrices()
            aug = np.zeros((6, 6))
            aug[:3, :3], aug[:3, 3:] = a, b
            mats[c.model] = expm(aug * dt)
    ad = np.stack([mats[c.model][:3, :3] for c in cases], axis=-1)   # (3, 3, m)
    bd = np.stack([mats[c.model][:3, 3] for c in cases], axis=-1)    # (3, m)
    x = np.zeros((3, m))
    x[1] = _arr(cases, lambda c: c.scenario.initial_depth)
    od = _arr(cases, lambda c: c.scenario.disturbance.output_depth)
    od_t = _arr(cases, lambda c: c.scenario.disturbance.output_depth_start)
    ref, ref_rate = _setpoints(cases, n, dt)
    # -- controller constants, per case
    mode = np.array([c.mode for c in cfgs])
    is_pid, has_lead = mode == 'pid', mode == 'fuzzy_lead'
    e_gain, de_gain, u_gain = (_arr(cfgs, lambda c, k=k: getattr(c, k))
                               for k in ('e_gain', 'de_gain', 'u_gain'))
    de_alpha = _arr(cfgs, lambda c: dt / (c.de_filter + dt))
    made = {}
    for c in cfgs:
        if c.lead not in made:
            made[c.lead] = LeadCompensator(c.lead, dt)
    leads = [made[c.lead] for c in cfgs]
    b0, b1, a1 = (np.array([getattr(ld, k) for ld in leads]) for k in ('b0', 'b1', 'a1'))
    lead_s = np.array([ld._s for ld in leads])
    ff_on = _arr(cfgs, lambda c: c.feedforward, bool)
    ff_u = _arr(cfgs, lambda c: c.feedforward_speed)
    lim = _arr(cfgs, lambda c: c.pitch_limit)
    dl = _arr(cfgs, lambda c: c.delta_limit)
    outer = _PidArrays([c.outer_pid for c in cfgs], -lim, lim)
    inner = _PidArrays([c.inner_pid for c in cfgs], -dl, dl)
    groups = {}
    for i, (c, ex) in enumerate(zip(cfgs, exacts)):
        if c.mode == 'pid':   # the fuzzy output of a PID case is never used
            continue
        # One engine per distinct rule base and kind (each config builds its own, equal ones).
        key = (_engine_key(c), ex)
        engine = c.fuzzy_engine if ex else FuzzyTable.of(c.fuzzy_engine, key[0])
        groups.setdefault(key, (engine, []))[1].append(i)
    fuzzy = [(engine, None if len(idx) == m else np.array(idx))
             for engine, idx in groups.values()]
    e_prev, de = None, np.zeros(m)
    out = {k: np.empty((n, m)) for k in ('depth', 'depth_true', 'delta_s', 'pitch')}
    ragged = bool((steps != n).any())
    for k in range(n):
        t = k * dt
        # DepthPlanePlant.measure (no bias, no noise)
        z = x[1]
        depth = np.where(t >= od_t, (z + 0.0) + od, z + 0.0)
        theta = x[2]
        out['depth'][k], out['depth_true'][k], out['pitch'][k] = depth, z, theta
        z_ref, z_ref_rate = ref[k], ref_rate[k]
        # DualLoopController.update
        e = z_ref - depth
        de_raw = np.zeros(m) if e_prev is None else (e - e_prev) / dt
        e_prev = e
        de = de + de_alpha * (de_raw - de)
        ff = np.where(ff_on, -z_ref_rate / ff_u, 0.0)
        v_pid, sat_pid, _ = outer.update(z_ref, depth, dt)
        if fuzzy:
            fz = np.zeros(m)
            x1, x2 = e_gain * e, de_gain * de
            for engine, idx in fuzzy:
                many = engine.many if isinstance(engine, MamdaniController) else engine
                if idx is None:
                    fz = many(x1, x2)
                else:
                    fz[idx] = many(x1[idx], x2[idx])
            f = u_gain * fz
            y = b0 * f + lead_s
            lead_s = np.where(has_lead, b1 * f - a1 * y, lead_s)
            v_fz = np.where(has_lead, y, f) + 0.0
            v = np.where(is_pid, v_pid, v_fz)
        else:
            v = v_pid
        # _finish
        theta_ref = (-v + ff) + 0.0
        theta_ref = np.where(theta_ref > lim, lim, np.where(theta_ref < -lim, -lim, theta_ref))
        u_sat, _, _ = inner.update(theta_ref, theta, dt)
        delta = -u_sat
        live = delta[k < steps] if ragged else delta
        if not np.all(np.isfinite(live)):
            raise FloatingPointError('run_batch: a non-finite command')
        out['delta_s'][k] = delta
        # DepthPlanePlant.step
        x = (ad[:, 0] * x[0] + ad[:, 1] * x[1] + ad[:, 2] * x[2]) + bd * delta
    out['t'] = np.arange(n) * dt
    out['depth_setpoint'] = ref
    out['steps'] = steps
    return out


def series(out, i):
    """The series of case ``i`` (its own steps) in the form ``scenario_metrics`` reads."""
    n = int(out['steps'][i]) if 'steps' in out else len(out['t'])
    return {'t': out['t'][:n], 'depth_setpoint': out['depth_setpoint'][:n, i],
            'depth': out['depth'][:n, i], 'depth_true': out['depth_true'][:n, i],
            'delta_s': out['delta_s'][:n, i], 'pitch': out['pitch'][:n, i]}

