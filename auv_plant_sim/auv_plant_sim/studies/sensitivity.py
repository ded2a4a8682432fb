"""How the paper's claims depend on what the paper leaves unsaid.

The paper gives its membership functions, rule table and Ziegler-Nichols procedure, but not
the fuzzy scaling gains (e, de, u), the lead's zero, pole and gain, the PID's form and
anti-windup, nor (exactly) its sinusoid. The study varies them two at a time around the
values config/paper.yaml ships (``PANELS``, each a small grid through the paper's point),
runs the paper's scenarios for every variant (``batch.run_batch``: all variants stepped
together, spread over processes), measures every claim at every variant (``claims``), and
finds the variant most favourable to the paper (the most claims holding, then the lowest
fuzzy+lead sinusoid error relative to its amplitude) and what it costs elsewhere.

``run_space(workers, cache_dir)`` returns everything the report needs; ``figure`` draws the
claim verdicts as a grid of small heatmaps (rows: claims, columns: parameter pairs);
``favourable_yaml`` writes the favourable variant as an overlay on config/paper.yaml.
"""

from dataclasses import replace
import hashlib
import json
import math
import multiprocessing
import os
import time

from auv_depth_control.lead import LeadConfig
from auv_plant_sim.studies.batch import Case, prepare_tables, run_batch, series
from auv_plant_sim.studies.claims import measure_claims, tracks
from auv_plant_sim.studies.metrics import actuator_activity
from auv_plant_sim.studies.scenarios import (
    PAPER_SCENARIOS,
    ROBUSTNESS_CASES,
    scenario_metrics,
)

__all__ = ['PAPER_POINT', 'PANELS', 'AXIS_LABELS', 'claim_space', 'config_for', 'run_space',
           'figure', 'favourable_yaml', 'space_markdown']

# config/paper.yaml's values of what the paper leaves unsaid (lead: K = 1, T = 2 s,
# alpha = 0.1: zero 1/T = 0.5 rad/s, pole 1/(alpha T) = 5 rad/s).
PAPER_POINT = {'e_gain': 2.0, 'de_gain': 1.0, 'u_gain': 3.0, 'lead_gain': 1.0,
               'lead_zero': 0.5, 'lead_pole': 5.0, 'sine_amplitude': 5.0,
               'sine_period': 60.0, 'pid_form': 'project'}
# (x, y, x values, y values): each grid holds the paper's value on both axes.
PANELS = (
    ('e_gain', 'u_gain', (0.5, 1.0, 2.0, 4.0), (1.5, 3.0, 6.0, 12.0)),
    ('de_gain', 'u_gain', (0.25, 0.5, 1.0, 2.0), (1.5, 3.0, 6.0, 12.0)),
    ('lead_zero', 'lead_pole', (0.125, 0.25, 0.5, 1.0), (2.5, 5.0, 10.0, 20.0)),
    ('lead_gain', 'lead_zero', (0.5, 1.0, 2.0, 4.0), (0.125, 0.25, 0.5, 1.0)),
    ('sine_amplitude', 'sine_period', (1.0, 2.5, 5.0, 7.5), (30.0, 45.0, 60.0, 90.0)),
)
AXIS_LABELS = {'e_gain': 'e gain [1/m]', 'de_gain': 'de gain [s/m]', 'u_gain': 'u gain',
               'lead_gain': 'lead gain K', 'lead_zero': 'lead zero 1/T [rad/s]',
               'lead_pole': 'lead pole 1/(alpha T) [rad/s]',
               'sine_amplitude': 'sine amplitude [m]', 'sine_period': 'sine period [s]'}
FORMS = ('project', 'textbook')
STEP, DIST = 10.0, 2.0      # the paper's step and output disturbance, m
ACTIVITY_WINDOW = 60.0      # s, the fin activity at the end of each run
_SOURCES = ('batch.py', 'claims.py', 'sensitivity.py', 'scenarios.py', 'metrics.py')


def _pid_form(cfg, form):
    if form == 'project':
        return cfg
    return replace(cfg, **{loop: replace(getattr(cfg, loop), derivative_on='error',
                                         anti_windup='clamp')
                           for loop in ('outer_pid', 'inner_pid')})


def config_for(base, point, mode):
    """The DualLoopConfig of ``point`` (PAPER_POINT's keys) in ``mode`` from ``base``."""
    zero, pole = point['lead_zero'], point['lead_pole']
    cfg = replace(base, mode=mode, e_gain=point['e_gain'], de_gain=point['de_gain'],
                  u_gain=point['u_gain'],
                  lead=LeadConfig(point['lead_gain'], 1.0 / zero, zero / pole))
    return _pid_form(cfg, point['pid_form'])


def _sine(point):
    sc = PAPER_SCENARIOS['sinusoid']
    return replace(sc, setpoint=replace(sc.setpoint, sine_amplitude=point['sine_amplitude'],
                                        sine_period=point['sine_period']))


def _keys(point):
    """The runs a point needs: {role: (scenario kind, mode, relevant values)}."""
    p = point
    fz = (p['e_gain'], p['de_gain'], p['u_gain'])
    fl = fz + (p['lead_gain'], p['lead_zero'], p['lead_pole'])
    sine = (p['sine_amplitude'], p['sine_period'])
    keys = {'fuzzy.step': ('disturbance', 'fuzzy', fz),
            'fuzzy_lead.dist': ('disturbance', 'fuzzy_lead', fl),
            'fuzzy_lead.sine': ('sinusoid', 'fuzzy_lead', fl + sine)}
    for f in FORMS:
        keys[f'pid.{f}.step'] = ('disturbance', 'pid', (f,))
        keys[f'pid.{f}.sine'] = ('sinusoid', 'pid', (f,) + sine)
    return keys


def _case(base, model, point, key):
    kind, mode, _ = key
    pt = dict(point)
    if mode == 'pid':
        pt['pid_form'] = key[2][0]
    sc = _sine(pt) if kind == 'sinusoid' else PAPER_SCENARIOS['disturbance']
    return Case(sc, config_for(base, pt, mode), model)


def _metrics_job(job):
    cases, exact = job
    out = run_batch(cases, exact=exact)
    res = []
    for i, c in enumerate(cases):
        s = series(out, i)
        m = scenario_metrics(c.scenario, s)
        # The fin's activity over the last minute (a limit cycle shows here).
        act = actuator_activity(s['t'], s['delta_s'], delta_limit=c.config.delta_limit,
                                window=ACTIVITY_WINDOW)
        m.update({f'last_{k}': v for k, v in act.items()})
        res.append({k: (float(v) if isinstance(v, (int, float)) else v) for k, v in m.items()})
    return res


class Runs:
    """The metrics of closed-loop cases, computed in as few batches as the study's
    dependencies allow. ``want`` gathers cases (with their engine: exact, or the
    ``FuzzyTable``); ``get`` runs every case gathered and not yet run in ONE batch per worker
    (all durations, modes and both engines together: ``batch.run_batch`` steps each case
    elementwise, so its numbers are those of any other batch), then returns the metrics of
    the cases asked for. A case is run once (keyed by its full repr and engine; a PID case
    has no fuzzy engine, so its engine flag does not count)."""

    def __init__(self, workers=1):
        self.workers = workers
        self.done = {}
        self.wanted = {}
        self.batches = 0     # batch runs made (one per worker and ``get`` that ran cases)
        self.computed = 0    # cases run

    @staticmethod
    def _key(case, exact):
        return repr(case), bool(exact) and case.config.mode != 'pid'

    def want(self, cases, exact=False):
        for c in cases:
            k = self._key(c, exact)
            if k not in self.done:
                self.wanted[k] = (c, k[1])
        return self

    def get(self, cases, exact=False):
        self.want(cases, exact)
        if self.wanted:
            todo = list(self.wanted.items())
            self.wanted = {}
            mets = _run_jobs([c for _, (c, _) in todo], [e for _, (_, e) in todo],
                             self.workers)
            self.batches += min(self.workers, len(todo))
            self.computed += len(todo)
            self.done.update((k, m) for (k, _), m in zip(todo, mets))
        return [self.done[self._key(c, exact)] for c in cases]


def _run_jobs(cases, exact, workers):
    """Metrics of every case (``exact``: one flag per case), the cases split over
    ``workers`` processes, one batch each."""
    parts = max(1, min(workers, len(cases)))
    jobs = [([cases[i] for i in range(p, len(cases), parts)],
             [exact[i] for i in range(p, len(cases), parts)]) for p in range(parts)]
    prepare_tables([c for c, e in zip(cases, exact) if not e])   # before the workers fork
    if parts > 1:
        with multiprocessing.get_context('forkserver').Pool(parts) as pool:
            results = pool.map(_metrics_job, jobs)
    else:
        results = [_metrics_job(j) for j in jobs]
    out = [None] * len(cases)
    for p, res in enumerate(results):
        out[p::parts] = res
    return out


def _run_cases(cases, workers, exact=False):
    """Metrics of every case (one batch per worker); ``exact``: the exact fuzzy engine, else
    its FuzzyTable."""
    return Runs(workers).get(cases, exact)


def _point_metrics(point, got, robust=None):
    k = _keys(point)
    g = {role: got[key] for role, key in k.items()}
    return {'amplitude': point['sine_amplitude'], 'step_size': STEP, 'disturbance': DIST,
            'pid': {f: {'step': g[f'pid.{f}.step'], 'sine': g[f'pid.{f}.sine']}
                    for f in FORMS},
            'fuzzy': {'step': g['fuzzy.step']},
            'fuzzy_lead': {'step': g['fuzzy_lead.dist'], 'dist': g['fuzzy_lead.dist'],
                           'sine': g['fuzzy_lead.sine']},
            'robust': robust}


def _points():
    pts = []
    for x, y, xs, ys in PANELS:
        for yv in ys:
            for xv in xs:
                pts.append(dict(PAPER_POINT, **{x: xv, y: yv}))
    return pts


def _rank(claims, m, point):
    """Higher is more favourable: claims holding, then a smaller relative sinusoid error."""
    rms = m['fuzzy_lead']['sine'].get('rms_error')
    rel = rms / point['sine_amplitude'] if rms is not None and math.isfinite(rms) else 1e9
    return (sum(1 for k, c in claims.items() if k != 5 and c['holds']), -rel)


def _robust_cases(base, model, point, modes):
    cases, tags = [], []
    for name, scale in ROBUSTNESS_CASES.items():
        plant = model.scaled(**scale)
        for tag, mode, form in modes:
            pt = dict(point, pid_form=form)
            for kind, sc in (('step', PAPER_SCENARIOS['step_pos']), ('sine', _sine(pt))):
                cases.append(Case(sc, config_for(base, pt, mode), plant))
                tags.append((tag, name, kind))
    return cases, tags


def _robust_rows(tags, mets):
    rows = {}
    for (tag, name, kind), m in zip(tags, mets):
        lst = rows.setdefault(tag, [])
        if not lst or lst[-1]['case'] != name:
            lst.append({'case': name})
        lst[-1][kind] = m
    return rows


def _digest(base, model, workers_free_inputs):
    h = hashlib.sha256()
    here = os.path.dirname(os.path.abspath(__file__))
    for name in _SOURCES:
        with open(os.path.join(here, name), 'rb') as f:
            h.update(f.read())
    import auv_depth_control
    core = os.path.dirname(os.path.abspath(auv_depth_control.__file__))
    for name in ('pid.py', 'lead.py', 'fuzzy.py', 'dual_loop.py', 'setpoint.py'):
        with open(os.path.join(core, name), 'rb') as f:
            h.update(f.read())
    h.update(repr((base, model, workers_free_inputs)).encode())
    return h.hexdigest()[:20]


_MODES = (('fuzzy_lead', 'fuzzy_lead', 'project'), ('pid', 'pid', 'project'),
          ('pid_textbook', 'pid', 'textbook'))


def _exact_keys(points):
    """The fuzzy runs of ``points`` that are rerun with the exact engine."""
    return sorted({k for p in points for k in _keys(p).values() if k[1] != 'pid'}, key=repr)


def _cross(fav):
    """The favourable controller on the paper's own sinusoid."""
    return dict(fav, sine_amplitude=PAPER_POINT['sine_amplitude'],
                sine_period=PAPER_POINT['sine_period'])


def run_space(base, model, workers=1, cache_dir=None, runs=None):
    """The study: every panel point's claims, the favourable variant and the robustness at
    the paper's point and at it. ``base``: the paper's DualLoopConfig; ``model``: its plant.
    Returns a JSON-able dict; with ``cache_dir`` a result for the same inputs (code, base,
    model, grid) is read back instead of recomputed. ``runs``: a ``Runs`` to share (cases
    the caller ``want``s there are run in the study's first batch).

    Two batches: (1) the grid (FuzzyTable), the paper's point with the exact engine and its
    plant cases; (2) once the grid has ranked the points, for the two candidates of the
    favourable variant (the grid's best and the panels' bests combined) every run the
    favourable variant needs, so that the second batch is the last whichever wins."""
    t0 = time.perf_counter()
    digest = _digest(base, model, (PAPER_POINT, PANELS))
    path = os.path.join(cache_dir, f'sensitivity-{digest}.json') if cache_dir else None
    if path and os.path.isfile(path):
        with open(path) as f:
            res = json.load(f)
        res['cached'] = True
        res['wall_s'] = time.perf_counter() - t0
        return res
    points = _points()
    keys = sorted({key for p in points for key in _keys(p).values()}, key=repr)
    owner = {}
    for p in points:
        for key in _keys(p).values():
            owner.setdefault(key, p)
    runs = runs or Runs(workers)
    # Batch 1: the grid, and what the paper's point needs whatever the grid says.
    grid = [_case(base, model, owner[k], k) for k in keys]
    runs.want(grid)
    runs.want([_case(base, model, owner[k], k) for k in _exact_keys([PAPER_POINT])],
              exact=True)
    rc, rt = _robust_cases(base, model, PAPER_POINT, _MODES)
    runs.want(rc)
    mets = runs.get(grid)
    got = dict(zip(keys, mets))
    table = []
    for p in points:
        m = _point_metrics(p, got)
        cl = measure_claims(m)
        table.append({'point': p, 'claims': {str(k): c['holds'] for k, c in cl.items()},
                      'rank': _rank(cl, m, p), 'metrics': m})
    best = max(table, key=lambda r: r['rank'])
    # One more candidate: each panel's most favourable values together.
    combo = dict(PAPER_POINT)
    for x, y, xs, ys in PANELS:
        rows = _panel_points(table, x, y, xs, ys)
        top = max(rows, key=lambda r: r['rank'])['point']
        combo[x], combo[y] = top[x], top[y]
    extra = [k for k in _keys(combo).values() if k not in got]
    extra_cases = [_case(base, model, combo, k) for k in extra]
    # Batch 2: combo's own runs, and for both candidates what the favourable one needs.
    runs.want(extra_cases)
    for cand in (best['point'], combo):
        runs.want([_case(base, model, owner.get(k, cand), k)
                   for k in _exact_keys([PAPER_POINT, cand])], exact=True)
        cross = _cross(cand)
        runs.want([_case(base, model, cross, k) for k in _keys(cross).values()], exact=True)
        runs.want(_robust_cases(base, model, cand, _MODES)[0])
    if extra:
        got.update(zip(extra, runs.get(extra_cases)))
    mc = _point_metrics(combo, got)
    cc = measure_claims(mc)
    if _rank(cc, mc, combo) > tuple(best['rank']):
        best = {'point': combo, 'claims': {str(k): c['holds'] for k, c in cc.items()},
                'rank': _rank(cc, mc, combo), 'metrics': mc}
    fav = best['point']
    # The paper's and the favourable points again with the exact fuzzy engine: the table's
    # bilinear surface is smoother than the engine near e = de = 0, enough to hide the fin's
    # limit cycle at high gains (test_batch.py). Their numbers below are exact.
    exact = _exact_keys([PAPER_POINT, fav])
    got.update(zip(exact, runs.get([_case(base, model, owner.get(k, fav), k) for k in exact],
                                   exact=True)))
    # The favourable controller on the paper's own sinusoid (what it costs there).
    cross = _cross(fav)
    ck = _keys(cross)
    more = [k for k in ck.values() if k not in got or k[1] != 'pid']
    if more:
        got.update(zip(more, runs.get([_case(base, model, cross, k) for k in more],
                                      exact=True)))
    extra += more
    fc, ft = _robust_cases(base, model, fav, _MODES)
    rm = runs.get(rc + fc)
    robust_paper, robust_fav = _robust_rows(rt, rm[:len(rc)]), _robust_rows(ft, rm[len(rc):])
    paper_m = _point_metrics(PAPER_POINT, got, robust_paper)
    fav_m = _point_metrics(fav, got, robust_fav)
    res = {'points': [{'point': r['point'], 'claims': r['claims'],
                       'measures': _measures(r['metrics'])} for r in table],
           'paper': {'point': PAPER_POINT, 'metrics': paper_m},
           'favourable': {'point': fav, 'metrics': fav_m,
                          'paper_sine': {'fuzzy_lead': got[ck['fuzzy_lead.sine']],
                                         'pid': got[ck['pid.project.sine']]}},
           'runs': len(keys) + len(extra) + len(exact) + len(rc) + len(fc), 'cached': False}
    res['wall_s'] = time.perf_counter() - t0
    if path:
        os.makedirs(cache_dir, exist_ok=True)
        with open(path, 'w') as f:
            json.dump(res, f, default=float)
    return res


def _measures(m):
    """The number behind each claim's verdict at one point (for the heatmap labels)."""
    fl, fz = m['fuzzy_lead'], m['fuzzy']
    ts_l, ts_f = fl['step'].get('settling_time'), fz['step'].get('settling_time')
    out = {1: m['pid']['project']['step'].get('overshoot_pct'),
            '2p': m['pid']['project']['sine'].get('phase_lag_s'),
            '2t': m['pid']['textbook']['sine'].get('phase_lag_s'),
            3: fl['sine'].get('rms_error'),
            4: (ts_l / ts_f) if ts_l and ts_f and math.isfinite(ts_l) and math.isfinite(ts_f)
            else math.nan,
            6: fl['dist'].get('recovery_time'),
            '2p_holds': not tracks(m['pid']['project']['sine'], m['amplitude']),
            '2t_holds': not tracks(m['pid']['textbook']['sine'], m['amplitude'])}
    return {str(k): v for k, v in out.items()}


# rows of the figure: (label, claim key in 'claims' or measures, measure key, format)
_ROWS = (
    ('2: PID lags\n(project form)', '2p_holds', '2p', 'lag {:.2f} s'),
    ('2: PID lags\n(textbook form)', '2t_holds', '2t', 'lag {:.2f} s'),
    ('3: fuzzy+lead\nregulates & tracks', 3, 3, 'RMS {:.2f}'),
    ('4: lead speeds\nthe fuzzy step', 4, 4, 'x{:.2f}'),
    ('6: rejects output\ndisturbance', 6, 6, '{:.0f} s'),
)


def _applies(measure, x):
    """Whether a panel's parameters can change a claim's measure at all: the PID's (claim 2)
    only the sinusoid's, the step's and the disturbance's (claims 4, 6) all but those."""
    if str(measure).startswith('2'):
        return x.startswith('sine')
    if str(measure) in ('4', '6'):
        return not x.startswith('sine')
    return True


def figure(space, path):
    """Rows: claims; columns: PANELS; cell colour: holds (green) / does not (red), label: the
    measure; a frame marks the paper's values."""
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib.colors import ListedColormap
    import matplotlib.pyplot as plt
    import numpy as np
    pts = space['points']
    fig, axes = plt.subplots(len(_ROWS), len(PANELS), figsize=(3.0 * len(PANELS),
                                                               2.4 * len(_ROWS)))
    cmap = ListedColormap(['#e8a0a0', '#9fd49f'])
    for j, (x, y, xs, ys) in enumerate(PANELS):
        sel = _panel_points(pts, x, y, xs, ys)
        for i, (label, ck, mk, fmt) in enumerate(_ROWS):
            ax = axes[i, j]
            if j == 0:
                ax.annotate(label, (-0.45, 0.5), xycoords='axes fraction', ha='right',
                            va='center', fontsize=8)
            if not _applies(mk, x):
                ax.set_axis_off()
                ax.text(0.5, 0.5, 'no effect:\n' + ('the PID has no fuzzy\nor lead parameters'
                                                    if str(mk).startswith('2') else
                                                    'a step has no sinusoid'),
                        ha='center', va='center', fontsize=7, color='0.4',
                        transform=ax.transAxes)
                continue
            grid = np.full((len(ys), len(xs)), np.nan)
            for p in sel:
                a, b = ys.index(p['point'][y]), xs.index(p['point'][x])
                h = p['measures'][ck] if isinstance(ck, str) else p['claims'][str(ck)]
                grid[a, b] = 1.0 if h else 0.0
                v = p['measures'][str(mk)]
                txt = fmt.format(v) if v is not None and math.isfinite(v) else 'n.s.'
                ax.text(b, a, txt, ha='center', va='center', fontsize=6)
            ax.imshow(grid, cmap=cmap, vmin=0, vmax=1, origin='lower', aspect='auto')
            ax.set_xticks(range(len(xs)), [f'{v:g}' for v in xs], fontsize=6)
            ax.set_yticks(range(len(ys)), [f'{v:g}' for v in ys], fontsize=6)
            px, py = xs.index(PAPER_POINT[x]), ys.index(PAPER_POINT[y])
            ax.add_patch(plt.Rectangle((px - 0.5, py - 0.5), 1, 1, fill=False, lw=2,
                                       ec='k'))
            ax.set_xlabel(AXIS_LABELS[x], fontsize=6, labelpad=1)
            ax.set_ylabel(AXIS_LABELS[y], fontsize=7)
    fig.suptitle('Where each claim holds (green) or not (red) as the unsaid parameters '
                 'vary two at a time; black frame: config/paper.yaml', fontsize=10)
    # (tight_layout would lay the 400 labels out twice: fixed margins instead)
    fig.subplots_adjust(left=0.15, right=0.99, bottom=0.05, top=0.94, wspace=0.35,
                        hspace=0.4)
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def _panel_points(pts, x, y, xs, ys):
    """The points of one panel: the others at the paper's values, x and y on the grid (one
    per cell: the paper's point belongs to every panel)."""
    cells = {}
    for p in pts:
        v = p['point']
        if v[x] in xs and v[y] in ys and all(v[k] == PAPER_POINT[k] for k in PAPER_POINT
                                             if k not in (x, y)):
            cells.setdefault((v[x], v[y]), p)
    return list(cells.values())


def _depends_on(space, claim):
    """The parameters whose panels hold both verdicts for ``claim``."""
    on = []
    for x, y, xs, ys in PANELS:
        sel = _panel_points(space['points'], x, y, xs, ys)
        vals = {_holds(p, claim) for p in sel}
        if len(vals) > 1:
            on += [v for v in (x, y) if v not in on]
    return on


def _holds(p, claim):
    return p['claims'][str(claim)]


def claim_space(space):
    """{claim: {'n', 'holds', 'on'}} over the variants tried (claim 5 only at two points)."""
    out = {}
    for k in (1, 2, 3, 4, 6):
        hs = [_holds(p, k) for p in space['points']]
        out[k] = {'n': len(hs), 'holds': sum(hs), 'on': _depends_on(space, k)}
    return out


def favourable_yaml(point, path):
    """The favourable variant as an overlay on config/paper.yaml."""
    p = point
    lines = ['# Overlay on config/paper.yaml: the variant of what the paper leaves unsaid that '
             'is most', '# favourable to its claims (auv_plant_sim.studies.sensitivity, the '
             'main job finds it', '# again on every run). Only these values differ from '
             'paper.yaml.',
             f'#   experiment --base paper.yaml --params-file {os.path.basename(path)}',
             '/**/depth_controller:', '  ros__parameters:',
             f'    fuzzy.e_gain: {p["e_gain"]!r}', f'    fuzzy.de_gain: {p["de_gain"]!r}',
             f'    fuzzy.u_gain: {p["u_gain"]!r}', f'    lead.gain: {p["lead_gain"]!r}',
             f'    lead.time_constant: {1.0 / p["lead_zero"]!r}',
             f'    lead.alpha: {p["lead_zero"] / p["lead_pole"]!r}']
    if p['pid_form'] == 'textbook':
        for loop in ('outer_pid', 'inner_pid'):
            lines += [f'    {loop}.derivative_on: error', f'    {loop}.anti_windup: clamp']
    if (p['sine_amplitude'], p['sine_period']) != (5.0, 60.0):
        lines += ['/**/setpoint:', '  ros__parameters:',
                  f'    sine.amplitude: {p["sine_amplitude"]!r}',
                  f'    sine.period: {p["sine_period"]!r}']
    with open(path, 'w') as f:
        f.write('\n'.join(lines) + '\n')
    return path


def space_markdown(space):
    """The favourable variant and what it costs against the paper's point."""
    pp, fp = space['paper'], space['favourable']
    diff = {k: (PAPER_POINT[k], v) for k, v in fp['point'].items() if PAPER_POINT[k] != v}
    lines = ['Most favourable variant tried: '
             + (', '.join(f'{k} {a:g} -> {b:g}' if isinstance(a, float) else f'{k} {a} -> {b}'
                          for k, (a, b) in diff.items()) or "the paper's own values") + '.',
             '', '| metric | config/paper.yaml | favourable |', '|---|---|---|']

    def g(m, *path):
        for p in path:
            m = m.get(p, {}) if isinstance(m, dict) else {}
        return m if isinstance(m, (int, float)) else math.nan

    rows = [('fuzzy+lead step settling [s]', ('fuzzy_lead', 'step', 'settling_time')),
            ('fuzzy+lead step overshoot [%]', ('fuzzy_lead', 'step', 'overshoot_pct')),
            ('fuzzy+lead max abs delta_s rate [rad/s]',
             ('fuzzy_lead', 'step', 'max_abs_delta_s_rate')),
            ('fuzzy (no lead) step settling [s]', ('fuzzy', 'step', 'settling_time')),
            ('fuzzy+lead sine RMS [m]', ('fuzzy_lead', 'sine', 'rms_error')),
            ('fuzzy+lead sine lag [s]', ('fuzzy_lead', 'sine', 'phase_lag_s')),
            ('fuzzy+lead disturbance recovery [s]', ('fuzzy_lead', 'dist', 'recovery_time')),
            ('fuzzy+lead fin travel in the last 60 s of the disturbance run [rad/s]',
             ('fuzzy_lead', 'dist', 'last_delta_s_tv_per_s')),
            ('fuzzy+lead fin saturated, last 60 s of the disturbance run [share]',
             ('fuzzy_lead', 'dist', 'last_saturated_fraction')),
            ('fuzzy+lead fin travel in the last 60 s of the sinusoid [rad/s]',
             ('fuzzy_lead', 'sine', 'last_delta_s_tv_per_s')),
            ('PID (project) sine RMS [m]', ('pid', 'project', 'sine', 'rms_error')),
            ('PID (textbook) sine RMS [m]', ('pid', 'textbook', 'sine', 'rms_error'))]
    for label, path in rows:
        a, b = g(pp['metrics'], *path), g(fp['metrics'], *path)
        lines.append(f'| {label} | {a:.3g} | {b:.3g} |')
    ps = fp.get('paper_sine', {})
    for who, label in (('fuzzy_lead', 'fuzzy+lead'), ('pid', 'PID (project)')):
        a = g(pp['metrics'], who, *(('sine',) if who == 'fuzzy_lead' else ('project', 'sine')),
              'rms_error')
        b = g(ps, who, 'rms_error')
        lines.append(f"| {label} RMS on the paper's sinusoid (5 m, 60 s) [m] | {a:.3g} | "
                     f'{b:.3g} |')
    for tag, label in (('fuzzy_lead', 'fuzzy+lead'), ('pid', 'PID')):
        for who, m in (('paper', pp['metrics']), ('favourable', fp['metrics'])):
            rows_ = m['robust'][tag]
            worst = max((r['sine'].get('rms_error', math.nan) for r in rows_), default=math.nan)
            m[f'_worst_{tag}'] = worst
        lines.append(f'| {label} worst sine RMS over the plant cases [m] | '
                     f'{pp["metrics"][f"_worst_{tag}"]:.3g} | '
                     f'{fp["metrics"][f"_worst_{tag}"]:.3g} |')
    return '\n'.join(lines)
