"""robustness_study: N randomized closed-loop cases from the nodes' YAML, and their metrics.

    robustness_study [-n 1000] [--duration 120] [--params-file F ...] [--range NAME=LO:HI ...]
                     [-p [plant_sim:]NAME:=VALUE ...] [--seed S] [--workers W] [--scalar]
                     [--worst 10] [--worst-by iae] [--markdown F] [--json F]

The base case is what the nodes would run: the plant_sim, depth_controller and setpoint blocks
of the parameter files (default: the shipped autopilot.yaml and plant_sim.yaml) over the
schema defaults, read with
``load_yaml_params`` and the node schemas, built with ``plant_from_params``,
``controller_from_params`` and ``setpoint_from_params``, at the controller's ``rate_hz``. Each
case overrides plant parameters: every ``--range`` name uniform in [LO, HI] (defaults:
``DEFAULT_RANGES``, the four model scale factors incl. the speed, heave and pitch-moment
disturbances of random size and start), every ``-p`` name fixed (``--set NAME=VALUE`` is
the old spelling; defaults: the sensor noise ``DEFAULT_FIXED``), and ``noise.seed`` = seed +
case index.

Two paths compute a case, one result (``test_robustness_study.py`` holds them equal to 1e-9):

- scalar: ``scenarios.run_scenario`` (DepthPlanePlant + DualLoopController), one case after
  another;
- vectorized (``run_vectorized``): the same controller, ``DualLoopController`` with
  ``batch=cases`` (the control law written once on a float/array backend), and the plant's
  arithmetic on numpy arrays, one element per case, for a linear plant, any controller
  configuration and mode. A nonlinear plant or a plant option the batched plant does not
  compute falls back to the scalar path.

Cases are split over ``--workers`` processes (default: the machine's cores), each running its
share vectorized (or scalar) and computing the metrics. The report gives for every metric of
``metrics.py`` that applies (``scenario_metrics``, ``limit_cycle_metrics``,
``actuator_activity`` over the last 60 s) the median, p90 and max over the cases (NaN = not
settled counted apart; booleans as the share true), and the worst cases by ``--worst-by``.
"""

import json
import math
import multiprocessing
import os
import sys
import time

import numpy as np
from scipy.linalg import expm

from auv_depth_control import cli
from auv_depth_control.dual_loop import DualLoopController
from auv_depth_control.exceptions import ConfigError
from auv_depth_control.parameters.controller import controller_from_params, CONTROLLER_PARAMS
from auv_depth_control.parameters.files import find_config
from auv_depth_control.parameters.schema import load_yaml_params
from auv_depth_control.parameters.setpoint import setpoint_from_params, SETPOINT_PARAMS
from auv_depth_control.progress import Progress
from auv_depth_control.setpoint import SetpointGenerator
from auv_plant_sim.params import plant_from_params, PLANT_PARAMS
from auv_plant_sim.remus import NONLINEAR_MODELS
from auv_plant_sim.studies.campaign import map_cases, SCHEDULER_ENV
from auv_plant_sim.studies.metrics import actuator_activity, limit_cycle_metrics
from auv_plant_sim.studies.scenarios import run_scenario, Scenario, scenario_metrics

__all__ = ['DEFAULT_FIXED', 'DEFAULT_RANGES', 'StudyBase', 'load_base', 'make_cases',
           'case_setup', 'run_scalar', 'run_vectorized', 'vectorizable', 'case_metrics',
           'run_study', 'summarize', 'markdown', 'main']

DEFAULT_RANGES = {
    'model.scale.m_q': (0.7, 1.3),
    'model.scale.m_theta': (0.7, 1.3),
    'model.scale.m_delta_s': (0.7, 1.3),
    'model.scale.u': (0.7, 1.3),            # forward speed
    'disturbance.heave_rate': (-0.05, 0.05),   # m/s
    'disturbance.heave_rate_start': (30.0, 90.0),
    'disturbance.pitch_moment': (-0.5, 0.5),   # N m
    'disturbance.pitch_moment_start': (30.0, 90.0),
}
DEFAULT_FIXED = {'noise.depth_std': 0.02, 'noise.pitch_std': 0.001, 'noise.pitch_rate_std': 0.002}
ACTIVITY_WINDOW = 60.0   # s, actuator activity and limit cycles over the last minute
SETTLE_AFTER = 20.0      # s after the last disturbance step before limit cycles are judged
MIN_WINDOW = 15.0        # s, the shortest limit-cycle window


class StudyBase:
    """The nodes' parameter values (plant, controller, setpoint) of the base case."""

    def __init__(self, files, duration):
        self.files = list(files)
        self.duration = float(duration)
        self.plant = load_yaml_params(self.files, 'plant_sim', PLANT_PARAMS)
        self.controller = load_yaml_params(self.files, 'depth_controller', CONTROLLER_PARAMS)
        self.setpoint = load_yaml_params(self.files, 'setpoint', SETPOINT_PARAMS)
        self.cfg, _ = controller_from_params(self.controller)
        self.rate = float(self.controller['rate_hz'])
        self.setpoint_config = setpoint_from_params(self.setpoint)


def load_base(files=None, duration=120.0):
    if not files:
        # The shipped defaults of each side: the controller's and the simulator's.
        files = [find_config('autopilot.yaml'), find_config('plant_sim.yaml')]
    return StudyBase(files, duration)


def make_cases(n, seed=0, ranges=None, fixed=None):
    """n dicts of plant-parameter overrides: uniform draws in ``ranges``, ``fixed`` values and
    a noise seed per case."""
    ranges = DEFAULT_RANGES if ranges is None else ranges
    fixed = DEFAULT_FIXED if fixed is None else fixed
    rng = np.random.default_rng(seed)
    names = sorted(ranges)
    lo = np.array([ranges[k][0] for k in names], float)
    hi = np.array([ranges[k][1] for k in names], float)
    draws = lo + (hi - lo) * rng.random((n, len(names)))
    cases = []
    for i in range(n):
        c = dict(fixed)
        c.update({k: float(v) for k, v in zip(names, draws[i])})
        c['noise.seed'] = int(seed + i) % (2 ** 31 - 1)
        cases.append(c)
    return cases


def case_setup(base, case):
    """(scenario, model, actuator, noise) of one case, built as the plant node builds them."""
    values = dict(base.plant)
    values.update(case)
    model, actuator, disturbance, noise, x0 = plant_from_params(values)
    sp = base.setpoint_config
    kind = 'sinusoid' if sp.profile == 'sinusoid' else 'step'
    sc = Scenario('robustness', sp, duration=base.duration, initial_depth=x0[1],
                  disturbance=disturbance, kind=kind)
    return sc, model, actuator, noise


def run_scalar(base, case):
    sc, model, actuator, noise = case_setup(base, case)
    return sc, run_scenario(sc, base.cfg, model, control_rate=base.rate, actuator=actuator,
                            noise=noise)


# Plant parameters the batched plant below computes (beside model.*, sim.* and remus.*, which
# the model and the RemusModel check cover): any other plant parameter that is not at its
# default (an option added later, e.g. a command delay or waves) sends the cases to the scalar
# path, which runs the plant node's own DepthPlanePlant.
_BATCHED_PLANT = frozenset((
    'actuator.limit', 'actuator.rate_limit', 'actuator.time_constant',
    'actuator.command_timeout', 'actuator.failsafe_command', 'initial.depth',
    'noise.depth_std', 'noise.depth_bias', 'noise.seed', 'noise.pitch_std',
    'noise.pitch_rate_std', 'disturbance.output_depth', 'disturbance.output_depth_start',
    'disturbance.pitch_moment', 'disturbance.pitch_moment_start', 'disturbance.heave_rate',
    'disturbance.heave_rate_start', 'disturbance.speed_scale', 'disturbance.speed_scale_start'))
_PLANT_DEFAULTS = {s.name: s.default for s in PLANT_PARAMS}


def _plant_unbatched(values):
    """The plant parameters set away from their defaults that the batched plant ignores."""
    return sorted(k for k, v in values.items()
                  if k in _PLANT_DEFAULTS and not k.startswith(('model.', 'sim.', 'remus.'))
                  and k not in _BATCHED_PLANT and v != _PLANT_DEFAULTS[k])


def vectorizable(base, setups, cases=None):
    """Whether ``run_vectorized`` computes these cases (else: the scalar path). Any controller
    configuration (the controller is ``DualLoopController`` itself, batched); the plant must
    be linear, without a speed change, with one initial depth and one actuator for all cases,
    and use no plant option the batched plant does not compute."""
    for case in cases or [{}]:
        if _plant_unbatched(dict(base.plant, **case)):
            return False
    for sc, model, act, noise in setups:
        if isinstance(model, NONLINEAR_MODELS) or sc.disturbance.speed_scale != 1.0 \
                or sc.initial_depth != setups[0][0].initial_depth:
            return False
        # The plant options of issue 17 (delays, quantisation, wave) run the scalar plant.
        if act.delay or noise.depth_delay or noise.depth_resolution \
                or sc.disturbance.wave_amplitude:
            return False
    return len({(a.limit, a.rate_limit, a.time_constant) for _, _, a, _ in setups}) == 1


def _noisy(x, on, std, draw):
    """x + std * draw where the sensor has noise (measure() adds nothing otherwise)."""
    if on is True:
        return x + std * draw
    if on is False:
        return x
    return np.where(on, x + std * draw, x)


def _clip(x, lo, hi):
    return np.minimum(np.maximum(x, lo), hi)


def run_vectorized(base, setups):
    """The cases of ``setups`` (from ``case_setup``) stepped together: returns (t, ref,
    depth, depth_true, delta_s), the last three of shape (steps, cases). The controller is
    ``DualLoopController(base.cfg, dt, batch=cases)``: the node's control law, run on arrays.
    The plant is DepthPlanePlant's arithmetic (exact discretization, actuator limits, the
    disturbances, the noise drawn as measure() draws it) on arrays, operation for operation;
    run_scenario's order: measure at t_k, control, hold over [t_k, t_k+1)."""
    dt = 1.0 / base.rate
    sc0 = setups[0][0]
    n = int(round(sc0.duration * base.rate)) + 1
    m = len(setups)
    act = setups[0][2]
    # -- plant: per-case exact discretization, disturbances, noise drawn as measure() draws
    # DepthPlanePlant._discretize (with the actuator lag: the model augmented with the
    # actuator state) and discretize_zoh (expm of [[A dt, B dt], [0, 0]]) for all cases in
    # one batched expm: the same Pade/scaling computation per matrix, 30x fewer calls.
    mats = [model.matrices() for _, model, _, _ in setups]
    tau = act.time_constant
    ns = 3 if tau == 0.0 else 4
    aug = np.zeros((m, ns + 3, ns + 3))
    aug[:, :3, :3] = [a for a, _ in mats]
    if tau == 0.0:
        aug[:, :3, 3:] = [b for _, b in mats]
    else:
        aug[:, :3, 3] = [b[:, 0] for _, b in mats]
        aug[:, 3, 3] = -1.0 / tau
        aug[:, 3, ns] = 1.0 / tau
        aug[:, :3, ns + 1:] = [b[:, 1:] for _, b in mats]
    e = expm(aug * dt)
    ad = [[np.ascontiguousarray(e[:, i, j]) for j in range(ns)] for i in range(ns)]
    bd = [[np.ascontiguousarray(e[:, i, ns + j]) for j in range(3)] for i in range(ns)]
    speed = np.array([-model.coefficients[3] for _, model, _, _ in setups])
    dist = [sc.disturbance for sc, _, _, _ in setups]
    col = lambda f: np.array([f(d) for d in dist], float)   # noqa: E731
    od, od_t = col(lambda d: d.output_depth), col(lambda d: d.output_depth_start)
    pm, pm_t = col(lambda d: d.pitch_moment), col(lambda d: d.pitch_moment_start)
    hr, hr_t = col(lambda d: d.heave_rate), col(lambda d: d.heave_rate_start)
    noises = [s[3] for s in setups]
    bias = np.array([z.depth_bias for z in noises])
    stds = [np.array([getattr(z, k) for z in noises])
            for k in ('depth_std', 'pitch_std', 'pitch_rate_std')]
    draws = [np.zeros((n, m)) for _ in range(3)]
    for i, z in enumerate(noises):
        on = [j for j in range(3) if stds[j][i] > 0.0]
        if on:
            d = np.random.default_rng(z.seed).standard_normal((n, len(on)))
            for col_i, j in enumerate(on):
                draws[j][:, i] = d[:, col_i]
    on = [(s > 0.0) if (s > 0.0).any() and not (s > 0.0).all() else bool((s > 0.0).all())
          for s in stds]   # per case, or one bool for all cases
    adm = np.array([[ad[i][j] for j in range(ns)] for i in range(ns)])   # (ns, ns, m)
    bdm = np.array([[bd[i][j] for j in range(3)] for i in range(ns)])    # (ns, 3, m)
    x = np.zeros((ns, m))
    x[1] = float(sc0.initial_depth)
    cmd_prev = np.zeros(m)
    # -- setpoint: one for all cases, from the same generator
    gen = SetpointGenerator(sc0.setpoint)
    sp = np.array([gen.sample(k * dt)[:2] for k in range(n)])
    ctrl = DualLoopController(base.cfg, dt, batch=m)
    update = ctrl.update
    out_depth, out_true, out_delta = (np.empty((n, m)) for _ in range(3))
    for k in range(n):
        t = k * dt
        # -- DepthPlanePlant.measure
        q, z, th = x[0], x[1], x[2]
        depth = z + bias
        depth = np.where(t >= od_t, depth + od, depth)
        depth = _noisy(depth, on[0], stds[0], draws[0][k])
        heave_in = np.where(t >= hr_t, hr, 0.0)
        theta_m = _noisy(th, on[1], stds[1], draws[1][k])
        q_m = _noisy(q, on[2], stds[2], draws[2][k])
        out_depth[k], out_true[k] = depth, z
        z_ref, z_ref_rate = sp[k]
        # -- the controller, as run_scenario calls it
        delta = update(z_ref, depth, theta_m, z_ref_rate, pitch_rate=q_m,
                       depth_rate=-speed * th + heave_in, speed=speed)
        out_delta[k] = delta
        # -- DepthPlanePlant.step(delta)
        cmd = delta
        if act.limit > 0.0:
            cmd = _clip(cmd, -act.limit, act.limit)
        if act.rate_limit > 0.0:
            st = act.rate_limit * dt
            cmd = _clip(cmd, cmd_prev - st, cmd_prev + st)
        cmd_prev = cmd
        uin = (cmd, np.where(t >= pm_t, pm, 0.0), heave_in)
        # x_i = sum_j Ad_ij x_j + Bd_i0 u0 + Bd_i1 u1 + Bd_i2 u2, summed in that order
        xs = (adm * x).sum(axis=1)
        x = xs + bdm[:, 0] * uin[0] + bdm[:, 1] * uin[1] + bdm[:, 2] * uin[2]
    t = np.arange(n) * dt
    return t, sp[:, 0], out_depth, out_true, out_delta


def case_metrics(sc, s, delta_limit):
    """Every metric that applies to a case's series ``s`` (t, depth_setpoint, depth,
    depth_true, delta_s)."""
    mets = scenario_metrics(sc, s)
    t = s['t']
    if t[-1] - t[0] >= ACTIVITY_WINDOW:
        # Limit cycles on the TRUE depth, in the part of the window after the last
        # disturbance step has had SETTLE_AFTER s to settle (at least the last MIN_WINDOW s):
        # the recovery from a step is a transient, not a limit cycle.
        d = sc.disturbance
        last = max([t[0]] + [start for size, start in (
            (d.heave_rate, d.heave_rate_start), (d.pitch_moment, d.pitch_moment_start),
            (d.output_depth, d.output_depth_start)) if size != 0.0])
        window = min(ACTIVITY_WINDOW, max(MIN_WINDOW, t[-1] - (last + SETTLE_AFTER)))
        mets.update(limit_cycle_metrics(t, s['depth'], s['delta_s'], window=window,
                                        depth_true=s['depth_true']))
        act = actuator_activity(t, s['delta_s'], delta_limit=delta_limit,
                                window=ACTIVITY_WINDOW)
        mets.update({f'last{ACTIVITY_WINDOW:g}s_{k}': v for k, v in act.items()})
    return mets


def _work(job):
    """One worker's share: (files, duration, cases, first index, scalar) -> metrics list."""
    files, duration, cases, scalar = job
    base = load_base(files, duration)
    setups = [case_setup(base, c) for c in cases]
    out = []
    if not scalar and vectorizable(base, setups, cases):
        t, ref, depth, true, delta = run_vectorized(base, setups)
        for i, (sc, _, _, _) in enumerate(setups):
            s = {'t': t, 'depth_setpoint': ref, 'depth': depth[:, i],
                 'depth_true': true[:, i], 'delta_s': delta[:, i]}
            out.append(case_metrics(sc, s, base.cfg.delta_limit))
        return out, 'vectorized'
    for c in cases:
        sc, s = run_scalar(base, c)
        out.append(case_metrics(sc, s, base.cfg.delta_limit))
    return out, 'scalar'


def run_study(files=None, n=1000, duration=120.0, seed=0, ranges=None, fixed=None,
              workers=None, scalar=False, chunks_per_worker=1, progress=None,
              scheduler=None):
    """Run the study; returns a dict with the cases, their metrics, the path and the time.
    ``progress``: a ``progress.Progress`` over the n cases, advanced as each share ends.
    ``scheduler``: a Dask scheduler (studies.campaign.map_cases; AUV_DASK_SCHEDULER too)."""
    base = load_base(files, duration)
    cases = make_cases(n, seed, ranges, fixed)
    workers = max(1, workers or os.cpu_count() or 1)
    parts = max(1, min(n, workers * (chunks_per_worker if not scalar else 8)))
    bounds = np.linspace(0, n, parts + 1).astype(int)
    jobs = [(base.files, duration, cases[a:b], scalar) for a, b in zip(bounds[:-1], bounds[1:])]
    t0 = time.perf_counter()
    def done(result, job):
        if progress is not None:
            progress.advance(len(job[2]))
        return result

    if scheduler is not None or os.environ.get(SCHEDULER_ENV):   # a Dask cluster (h20)
        results = [done(r, j) for r, j in zip(map_cases(_work, jobs, scheduler), jobs)]
    elif workers == 1:
        results = [done(_work(j), j) for j in jobs]
    else:
        ctx = multiprocessing.get_context('forkserver')   # no fork of a threaded process
        with ctx.Pool(workers) as pool:
            results = [done(r, j) for r, j in zip(pool.imap(_work, jobs), jobs)]
    wall = time.perf_counter() - t0
    metrics = [m for r, _ in results for m in r]
    return {'files': base.files, 'n': n, 'duration': duration, 'rate_hz': base.rate,
            'seed': seed, 'mode': base.cfg.mode, 'workers': workers,
            'path': sorted({p for _, p in results}), 'wall_s': wall,
            'ranges': ranges or DEFAULT_RANGES, 'fixed': fixed or DEFAULT_FIXED,
            'cases': cases, 'metrics': metrics}


def summarize(study, worst=10, worst_by='iae'):
    """{metric: {median, p90, max, nan, ...}} and the worst cases by ``worst_by``."""
    ms = study['metrics']
    dist = {}
    for k in ms[0]:
        vals = np.array([float(m[k]) for m in ms])
        finite = vals[np.isfinite(vals)]
        row = {'n': len(vals), 'not_finite': int(len(vals) - len(finite))}
        if isinstance(ms[0][k], (bool, np.bool_)):
            row['share_true'] = float(np.mean(vals))
        if len(finite):
            row.update(median=float(np.median(finite)), p90=float(np.percentile(finite, 90)),
                       max=float(np.max(finite)))
        dist[k] = row
    key = np.array([float(m.get(worst_by, math.nan)) for m in ms])
    key = np.where(np.isfinite(key), key, np.inf)
    order = np.argsort(-key, kind='stable')[:worst]
    worst_cases = [{'case': int(i), 'params': study['cases'][i], 'metrics': ms[i]}
                   for i in order]
    return {'distribution': dist, 'worst_by': worst_by, 'worst': worst_cases}


def _fmt(v):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return 'nan'
    return f'{v:.4g}' if isinstance(v, float) else str(v)


def markdown(study, summary):
    lines = [f'# Robustness study: {study["n"]} cases of {study["duration"]:g} s at '
             f'{study["rate_hz"]:g} Hz (mode {study["mode"]})', '',
             f'Parameter files: {", ".join(study["files"])}; seed {study["seed"]}; '
             f'{study["workers"]} workers, {"/".join(study["path"])} path; '
             f'{study["wall_s"]:.2f} s wall.', '',
             'Ranges (uniform): ' + ', '.join(f'{k} [{lo:g}, {hi:g}]' for k, (lo, hi)
                                              in sorted(study['ranges'].items())) + '; fixed: '
             + ', '.join(f'{k} = {v:g}' for k, v in sorted(study['fixed'].items()))
             + '; noise.seed = seed + case.', '',
             '| metric | median | p90 | max | not finite | share true |',
             '| --- | ---: | ---: | ---: | ---: | ---: |']
    for k, r in summary['distribution'].items():
        lines.append(f'| {k} | {_fmt(r.get("median"))} | {_fmt(r.get("p90"))} | '
                     f'{_fmt(r.get("max"))} | {r["not_finite"]} | '
                     f'{_fmt(r.get("share_true", ""))} |')
    shown = [k for k in ('iae', 'settling_time', 'overshoot', 'max_abs_delta_s', 'depth_p2p',
                         'limit_cycle') if k in summary['distribution']]
    names = sorted(study['ranges'])
    lines += ['', f'## Worst {len(summary["worst"])} cases by {summary["worst_by"]}', '',
              '| case | ' + ' | '.join(names + shown) + ' |',
              '| ---: | ' + ' | '.join('---:' for _ in names + shown) + ' |']
    for w in summary['worst']:
        lines.append(f'| {w["case"]} | ' + ' | '.join(
            [_fmt(w['params'][k]) for k in names] + [_fmt(w['metrics'][k]) for k in shown])
            + ' |')
    return '\n'.join(lines) + '\n'


# Bound of a study: cases x control steps (the vectorized path keeps three arrays of that
# size, 24 bytes per case-step: 50 million is 1.2 GB).
MAX_CASE_STEPS = 50_000_000


def _parser():
    p = cli.ArgumentParser(prog='robustness_study', description=__doc__.split('\n\n')[0])
    p.add_argument('-n', '--cases', type=cli.integer(1, 1_000_000), default=1000,
                   help='number of cases (1 to 1000000; cases x steps at most '
                   f'{MAX_CASE_STEPS:.0e})')
    p.add_argument('--duration', type=cli.positive(86400.0, 's'), default=120.0,
                   help='s of simulation per case (> 0, at most 86400)')
    p.add_argument('--params-file', action='append', default=[], type=cli.input_file,
                   help='ROS parameter file (repeatable; default the shipped autopilot.yaml '
                        'and plant_sim.yaml)')
    p.add_argument('--range', action='append', default=[], metavar='NAME=LO:HI',
                   type=cli.range_item,
                   help='plant parameter drawn uniformly (replaces the default ranges)')
    cli.add_override_argument(p, 'plant parameters only ([plant_sim:]NAME), fixed for every '
                              'case (replaces the default noise)')
    p.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                   help='deprecated spelling of -p plant_sim:NAME:=VALUE')
    p.add_argument('--seed', type=cli.integer(0, 2 ** 31 - 2), default=0)
    p.add_argument('--workers', type=cli.integer(1, 256), default=None,
                   help='processes (default: cores)')
    p.add_argument('--scalar', action='store_true', help='the scalar path only')
    p.add_argument('--worst', type=cli.integer(0, 1_000_000), default=10)
    p.add_argument('--worst-by', default='iae', help='metric the worst cases are ranked by')
    p.add_argument('--markdown', type=cli.output_file,
                   help='write the report here (default: print it)')
    p.add_argument('--json', type=cli.output_file,
                   help='write the distribution, worst cases and metrics here')
    return p


def _check(a):
    """Everything the study takes, checked before it runs: (ranges, fixed); ConfigError."""
    from auv_depth_control.parameters.schema import check_params_file, check_value
    from auv_plant_sim.studies.simulate import NODES
    for path in a.params_file:
        for node, specs in NODES.items():
            check_params_file(path, node, specs)
    base = load_base(a.params_file, a.duration)
    steps = a.duration * base.rate
    if steps < 1.0:
        raise ConfigError(f'--duration {a.duration:g} s: shorter than one control period '
                          f'({1.0 / base.rate:g} s at {base.rate:g} Hz)')
    if a.cases * steps > MAX_CASE_STEPS:
        raise ConfigError(f'-n {a.cases} x --duration {a.duration:g} s at {base.rate:g} Hz is '
                          f'{a.cases * steps:.3g} case-steps: at most {MAX_CASE_STEPS:.3g}')
    specs = {s.name: s for s in PLANT_PARAMS}

    def numeric(name, where):
        s = specs.get(name)
        if s is None:
            raise ConfigError(f'{where}: not a plant parameter: {name!r}')
        if s.kind not in ('float', 'int'):
            raise ConfigError(f'{where}: {name} is not a number ({s.kind})')
        return s

    ranges = {}
    for name, lo, hi in a.range:
        s = numeric(name, f'--range {name}')
        for v in (lo, hi):
            try:
                check_value(s, float(v) if s.kind == 'float' else v)
            except ConfigError as e:
                raise ConfigError(f'--range {name}={lo:g}:{hi:g}: {e}') from None
        ranges[name] = (lo, hi)
    items = list(a.params)
    for it in a.set:
        name, sep, raw = it.partition('=')
        if not sep or not name or not raw:
            raise ConfigError(f'--set {it}: expected NAME=VALUE')
        try:   # the old spelling took every value as a double
            value = float(raw)
        except ValueError:
            raise ConfigError(f'--set {it}: {raw!r} is not a number') from None
        items.append(cli.Override('plant_sim', name, value, f'plant_sim:{name}:={raw}'))
    for o in items:
        numeric(o.name, f'-p {o.text}')
    fixed = cli.resolve_overrides(items, {'plant_sim': PLANT_PARAMS}, 'plant_sim')['plant_sim']
    if a.worst_by != 'iae':   # the metric names: one case of the same study
        probe = run_study(a.params_file, 1, a.duration, a.seed, ranges or None, fixed or None,
                          1, a.scalar)
        if a.worst_by not in probe['metrics'][0]:
            raise ConfigError(f'--worst-by {a.worst_by}: no such metric (one of '
                              f'{", ".join(sorted(probe["metrics"][0]))})')
    return ranges or None, fixed or None


def main(argv=None):
    a = _parser().parse_args(argv)
    try:
        ranges, fixed = _check(a)
    except (ConfigError, OSError) as e:
        return cli.error('robustness_study', e)
    if a.set:
        print('robustness_study: --set NAME=VALUE is deprecated: use -p plant_sim:NAME:=VALUE',
              file=sys.stderr)
    workers = a.workers or os.cpu_count() or 1
    with Progress(a.cases, 'robustness_study cases', heartbeat=True) as progress:
        study = run_study(a.params_file, a.cases, a.duration, a.seed, ranges, fixed, workers,
                          a.scalar, progress=progress)
    summary = summarize(study, a.worst, a.worst_by)
    text = markdown(study, summary)
    if a.markdown:
        with open(a.markdown, 'w') as f:
            f.write(text)
    else:
        print(text)
    if a.json:
        with open(a.json, 'w') as f:
            json.dump({k: v for k, v in study.items() if k != 'metrics'} | summary
                      | {'metrics': study['metrics']}, f, indent=1, default=float)
    print(f'{study["n"]} cases in {study["wall_s"]:.2f} s ({"/".join(study["path"])}, '
          f'{study["workers"]} workers)', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
