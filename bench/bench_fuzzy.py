#!/usr/bin/env python3
"""Benchmark: one evaluation of the paper's fuzzy controller, ours against three peers.

Ours is ``auv_depth_control.fuzzy.paper_controller()`` (exact closed-form centroid). The peers,
scikit-fuzzy (skfuzzy.control), simpful and pyfuzzylite (fuzzylite), are each built from the
same ``PAPER_FUZZY`` dict: same universes, same triangles and shoulders (flat from the peak to
the universe end and beyond), the same 25 rules, AND = min, implication = min, aggregation =
max, centroid. Inputs outside a universe behave as ours (clipped to it, or, where the peer does
not clip, the flat shoulders give the same memberships).

Measured in one run, on one fixed set of random inputs in and beyond the universes:
  * time per single call (each call timed alone with perf_counter_ns; several passes over the
    input set per round, several rounds; median and p90 of all samples, and the spread of the
    per-round medians), and the ratio of each median to ours;
  * each peer's output error against our exact value (max abs and median abs over the set);
  * our vectorized path ``many``: time per point for 1e5 points (median over rounds) and its
    max difference to the scalar path.

Targets: ours <= 10 us median per single call, vectorized <= 1 us per point. A miss (or
--profile) prints a cProfile of the path that missed.

    python bench/bench_fuzzy.py [--json out.json] [--quick] [--profile] [--skip simpful]
"""

import argparse
import importlib.metadata
import math
import statistics
import sys
import time

from _common import (
    machine_facts,
    NoGC,
    print_facts,
    print_table,
    profile,
    summarize_ns,
    timer_overhead_ns,
    write_json,
)
import numpy as np

from auv_depth_control.fuzzy import paper_controller, PAPER_FUZZY

TARGET_SINGLE_US = 10.0
TARGET_VECTOR_US = 1.0

# Resolutions of the sampling peers (ours needs none). Defaults of each library where it has
# one; scikit-fuzzy has no default (the universe is an array the user gives).
SKFUZZY_INPUT_STEP = 0.01      # e, de universes: 801 and 601 points
SKFUZZY_OUTPUT_POINTS = 1001   # u universe: 1000 intervals of 3.75e-4
FUZZYLITE_RESOLUTION = None    # None = fuzzylite.IntegralDefuzzifier.default_resolution (1000)
SIMPFUL_SUBDIVISIONS = 1000    # simpful Mamdani_inference default

VARS = ('e', 'de', 'u')


def mf_specs(var):
    """[(label, kind, params)] of one PAPER_FUZZY variable."""
    from auv_depth_control.fuzzy import MF_KINDS
    v = PAPER_FUZZY[var]
    out, i = [], 0
    for label, kind in zip(v['labels'], v['types']):
        n = MF_KINDS[kind]
        out.append((label, kind, tuple(float(p) for p in v['points'][i:i + n])))
        i += n
    return out


def rule_triples():
    """[(e label, de label, u label)] of the 25 rules."""
    le, lde = PAPER_FUZZY['e']['labels'], PAPER_FUZZY['de']['labels']
    out = []
    for i, row in enumerate(PAPER_FUZZY['rules']):
        for j, lu in enumerate(row.split() if isinstance(row, str) else row):
            out.append((le[i], lde[j], lu))
    return out


def version(dist):
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return None


# ------------------------------------------------------------------------------------- peers

def build_skfuzzy(output_points=SKFUZZY_OUTPUT_POINTS, input_step=SKFUZZY_INPUT_STEP):
    import skfuzzy as fuzz
    from skfuzzy import control as sfc

    def universe(var, n):
        lo, hi = PAPER_FUZZY[var]['universe']
        grid = np.linspace(lo, hi, n)
        verts = [p for _, _, ps in mf_specs(var) for p in ps]
        return np.union1d(grid, verts)   # every MF vertex on the grid: exact memberships

    def add_terms(fv, var):
        lo, hi = PAPER_FUZZY[var]['universe']
        for label, kind, p in mf_specs(var):
            if kind == 'triangle':
                fv[label] = fuzz.trimf(fv.universe, list(p))
            elif kind == 'trapezoid':
                fv[label] = fuzz.trapmf(fv.universe, list(p))
            elif kind == 'left_shoulder':
                fv[label] = fuzz.trapmf(fv.universe, [lo, lo, p[0], p[1]])
            else:
                fv[label] = fuzz.trapmf(fv.universe, [p[0], p[1], hi, hi])

    def n_in(var):
        lo, hi = PAPER_FUZZY[var]['universe']
        return int(round((hi - lo) / input_step)) + 1

    e = sfc.Antecedent(universe('e', n_in('e')), 'e')
    de = sfc.Antecedent(universe('de', n_in('de')), 'de')
    u = sfc.Consequent(universe('u', output_points), 'u', defuzzify_method='centroid')
    for fv, var in ((e, 'e'), (de, 'de'), (u, 'u')):
        add_terms(fv, var)
    # Rule antecedent '&' is np.fmin (and_func default), implication clips (np.minimum),
    # accumulation is np.fmax (Consequent default).
    rules = [sfc.Rule(e[a] & de[b], u[c]) for a, b, c in rule_triples()]
    system = sfc.ControlSystem(rules)
    # clip_to_bounds=True (default) clips inputs like ours; cache=False so that repeated inputs
    # are computed, not looked up (the default cache would time a dict look-up).
    sim = sfc.ControlSystemSimulation(system, clip_to_bounds=True, cache=False)
    inp = sim.input

    def call(x1, x2):
        inp['e'] = x1
        inp['de'] = x2
        sim.compute()
        return float(sim.output['u'])   # compute() replaces the output dict

    note = (f'universes as arrays: e, de step {input_step} ({n_in("e")}, {n_in("de")} points), '
            f'u {output_points} points (step {0.375 / (output_points - 1):.3g}), plus every MF '
            'vertex; skfuzzy adds the cut points and integrates the sampled polyline; '
            'clip_to_bounds=True, cache=False')
    return call, note


def build_fuzzylite(resolution=FUZZYLITE_RESOLUTION):
    import fuzzylite as fl

    def terms(var):
        out = []
        for label, kind, p in mf_specs(var):
            if kind == 'triangle':
                out.append(fl.Triangle(label, *p))
            elif kind == 'trapezoid':
                out.append(fl.Trapezoid(label, *p))
            elif kind == 'left_shoulder':
                out.append(fl.Ramp(label, p[1], p[0]))   # 1 for x <= p0, 0 from p1
            else:
                out.append(fl.Ramp(label, p[0], p[1]))   # 0 up to p0, 1 for x >= p1
        return out

    def var_in(var):
        lo, hi = PAPER_FUZZY[var]['universe']
        return fl.InputVariable(name=var, minimum=lo, maximum=hi, lock_range=True,
                                terms=terms(var))

    lo, hi = PAPER_FUZZY['u']['universe']
    defuzz = fl.Centroid(resolution) if resolution else fl.Centroid()
    u = fl.OutputVariable(name='u', minimum=lo, maximum=hi, lock_range=False,
                          aggregation=fl.Maximum(), defuzzifier=defuzz, default_value=math.nan,
                          terms=terms('u'))
    block = fl.RuleBlock('paper', conjunction=fl.Minimum(), disjunction=fl.Maximum(),
                         implication=fl.Minimum(), activation=fl.General(),
                         rules=[fl.Rule.create(f'if e is {a} and de is {b} then u is {c}')
                                for a, b, c in rule_triples()])
    engine = fl.Engine('paper', input_variables=[var_in('e'), var_in('de')],
                       output_variables=[u], rule_blocks=[block])
    why = []
    if not engine.is_ready(why):
        raise RuntimeError(f'fuzzylite engine not ready: {why}')
    ev, dev = engine.input_variable('e'), engine.input_variable('de')
    process = engine.process

    def call(x1, x2):
        ev.value = x1
        dev.value = x2
        process()
        return u.value.item()   # a 1-element array

    note = (f'Centroid resolution {defuzz.resolution} (library default '
            f'{fl.IntegralDefuzzifier.default_resolution}; midpoint rule over the u universe); '
            'shoulders as Ramp; inputs lock_range=True')
    return call, note


def build_simpful(subdivisions=SIMPFUL_SUBDIVISIONS):
    import simpful as sf

    def lv(var):
        lo, hi = PAPER_FUZZY[var]['universe']
        sets = []
        for label, kind, p in mf_specs(var):
            if kind == 'triangle':
                fn = sf.Triangular_MF(*p)
            elif kind == 'trapezoid':
                fn = sf.Trapezoidal_MF(*p)
            elif kind == 'left_shoulder':
                fn = sf.Triangular_MF(p[0], p[0], p[1])   # a == b: 1 for all x < b
            else:
                fn = sf.Triangular_MF(p[0], p[1], p[1])   # b == c: 1 for all x >= b
            sets.append(sf.FuzzySet(function=fn, term=label))
        return sf.LinguisticVariable(sets, concept=var, universe_of_discourse=[lo, hi])

    fs = sf.FuzzySystem(show_banner=False, verbose=False)   # AND = min by default
    for var in VARS:
        fs.add_linguistic_variable(var, lv(var), verbose=False)
    fs.add_rules([f'IF (e IS {a}) AND (de IS {b}) THEN (u IS {c})'
                  for a, b, c in rule_triples()], verbose=False)
    setv, infer = fs.set_variable, fs.Mamdani_inference

    def call(x1, x2):
        setv('e', x1)
        setv('de', x2)
        return float(infer(['u'], subdivisions=subdivisions, aggregation_function=max)['u'])

    note = (f'Mamdani_inference subdivisions={subdivisions} (library default 1000; discrete '
            'centroid over linspace(lo, hi, n)); min cut, max aggregation; no input clipping '
            '(shoulders flat beyond the universe give the same memberships)')
    return call, note


PEERS = {
    'scikit-fuzzy': ('scikit-fuzzy', build_skfuzzy),
    'simpful': ('simpful', build_simpful),
    'pyfuzzylite': ('pyfuzzylite', build_fuzzylite),
}


# ------------------------------------------------------------------------------------ timing

def make_inputs(n, seed, beyond=1.25):
    """n (e, de) pairs, uniform over ``beyond`` times each universe (about its centre)."""
    rng = np.random.default_rng(seed)
    cols = []
    for var in ('e', 'de'):
        lo, hi = PAPER_FUZZY[var]['universe']
        c, h = 0.5 * (lo + hi), 0.5 * (hi - lo) * beyond
        cols.append(rng.uniform(c - h, c + h, n))
    return cols[0].tolist(), cols[1].tolist()


def time_single(fn, xs, ys, rounds, budget_s):
    """Per-call samples (ns): each call timed alone; passes per round sized to budget_s."""
    pc = time.perf_counter_ns
    for x, y in zip(xs[:5], ys[:5]):   # warm-up and calibration
        fn(x, y)
    t0 = pc()
    for x, y in zip(xs[:20], ys[:20]):
        fn(x, y)
    est = (pc() - t0) / 20 / 1e9
    passes = max(1, int(budget_s / (est * len(xs))))
    pairs = list(zip(xs, ys))
    samples, round_medians = [], []
    for _ in range(rounds):
        rs = []
        with NoGC():
            for _ in range(passes):
                for x, y in pairs:
                    t0 = pc()
                    fn(x, y)
                    t1 = pc()
                    rs.append(t1 - t0)
        samples += rs
        round_medians.append(statistics.median(rs) / 1e3)
    st = summarize_ns(samples)
    st.update(passes=passes, rounds=rounds, round_medians_us=round_medians)
    return st


def errors(fn, xs, ys, ref):
    out = np.array([fn(x, y) for x, y in zip(xs, ys)])
    err = np.abs(out - ref)
    if not np.all(np.isfinite(err)):
        return {'max_abs': math.inf, 'median_abs': math.inf,
                'nonfinite': int((~np.isfinite(err)).sum())}
    return {'max_abs': float(err.max()), 'median_abs': float(np.median(err))}


def time_vector(ctrl, n, rounds, seed):
    e, de = (np.asarray(a) for a in make_inputs(n, seed))
    ctrl.many(e[:1000], de[:1000])
    times = []
    for _ in range(rounds):
        with NoGC():
            t0 = time.perf_counter_ns()
            ctrl.many(e, de)
            times.append(time.perf_counter_ns() - t0)
    vec = ctrl.many(e, de)
    scal = np.array([ctrl(x, y) for x, y in zip(e.tolist(), de.tolist())])
    per_pt = [t / n / 1e3 for t in times]
    return {'points': n, 'rounds': rounds, 'median_us_per_point': statistics.median(per_pt),
            'min_us_per_point': min(per_pt), 'median_ms_total': statistics.median(times) / 1e6,
            'max_abs_diff_vs_scalar': float(np.max(np.abs(vec - scal)))}


# -------------------------------------------------------------------------------------- main

def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--points', type=int, default=200, help='size of the fixed input set')
    ap.add_argument('--seed', type=int, default=20240601)
    ap.add_argument('--rounds', type=int, default=5)
    ap.add_argument('--budget', type=float, default=1.0,
                    help='approximate seconds per round and implementation (>= 1 pass)')
    ap.add_argument('--vector-points', type=int, default=100_000)
    ap.add_argument('--vector-rounds', type=int, default=9)
    ap.add_argument('--skip', action='append', default=[], choices=sorted(PEERS),
                    help='leave out a peer (repeatable)')
    ap.add_argument('--no-convergence', action='store_true',
                    help='skip the fine-resolution cross-check of the peers')
    ap.add_argument('--quick', action='store_true', help='3 rounds, small budget (smoke run)')
    ap.add_argument('--profile', action='store_true', help='cProfile our paths in any case')
    ap.add_argument('--json', metavar='PATH', help="write the results as JSON ('-' = stdout)")
    a = ap.parse_args(argv)
    if a.quick:
        a.rounds, a.budget, a.vector_rounds = 3, 0.2, 3
        a.vector_points = min(a.vector_points, 20_000)

    facts = machine_facts()
    print_facts(facts)
    xs, ys = make_inputs(a.points, a.seed)
    n_out = sum(not (PAPER_FUZZY['e']['universe'][0] <= x <= PAPER_FUZZY['e']['universe'][1]
                     and PAPER_FUZZY['de']['universe'][0] <= y <= PAPER_FUZZY['de']['universe'][1])
                for x, y in zip(xs, ys))
    print(f'input set: {a.points} (e, de) pairs uniform over 1.25x the universes '
          f'(seed {a.seed}), {n_out} with e or de beyond its universe; '
          f'timer overhead {timer_overhead_ns():.0f} ns per sample (included)')

    ours = paper_controller()
    ref = np.array([ours(x, y) for x, y in zip(xs, ys)])
    results = {'facts': facts, 'settings': vars(a), 'implementations': {}}
    rows = []

    print('timing ours ...', file=sys.stderr)
    t_ours = time_single(ours, xs, ys, a.rounds, a.budget)
    results['implementations']['ours'] = {
        'version': 'workspace', 'timing': t_ours, 'ratio': 1.0,
        'error': {'max_abs': 0.0, 'median_abs': 0.0},
        'resolution': 'exact closed-form centroid (no sampling)'}
    rows.append(['ours (exact)', 'workspace', t_ours['median_us'], t_ours['p90_us'], 1.0, 0.0,
                 0.0, t_ours['passes'] * a.points * a.rounds])

    notes = {}
    for name, (dist, build) in PEERS.items():
        if name in a.skip:
            continue
        ver = version(dist)
        try:
            fn, note = build()
        except Exception as exc:   # a missing or broken peer is reported, not fatal
            print(f'{name}: not available ({type(exc).__name__}: {exc})', file=sys.stderr)
            results['implementations'][name] = {'version': ver, 'error': repr(exc)}
            continue
        print(f'timing {name} ...', file=sys.stderr)
        err = errors(fn, xs, ys, ref)
        t = time_single(fn, xs, ys, a.rounds, a.budget)
        ratio = t['median_us'] / t_ours['median_us']
        notes[name] = note
        results['implementations'][name] = {'version': ver, 'timing': t, 'ratio': ratio,
                                            'error': err, 'resolution': note}
        rows.append([name, ver, t['median_us'], t['p90_us'], ratio, err['max_abs'],
                     err['median_abs'], t['passes'] * a.points * a.rounds])

    print_table(['implementation', 'version', 'median us', 'p90 us', 'x ours',
                 'max |err|', 'median |err|', 'calls'], rows,
                title=f'Single call, {a.points} inputs, {a.rounds} rounds '
                      f'(error against our exact centroid; u universe is +-0.1875)')
    print('round medians (us): ' + '; '.join(
        f'{k}: ' + ', '.join(f'{m:.3g}' for m in v['timing']['round_medians_us'])
        for k, v in results['implementations'].items() if 'timing' in v))
    print('resolution settings:')
    print('  ours: exact closed-form centroid (no sampling)')
    for k, v in notes.items():
        print(f'  {k}: {v}')

    if not a.no_convergence:
        # If a peer is configured like ours, its error must vanish as its resolution grows.
        sub = slice(0, 20)
        conv = []
        fine = [('scikit-fuzzy', lambda: build_skfuzzy(output_points=20001), 'u 20001 points'),
                ('simpful', lambda: build_simpful(subdivisions=20000), 'subdivisions 20000'),
                ('pyfuzzylite', lambda: build_fuzzylite(resolution=200000),
                 'resolution 200000')]
        for name, build, what in fine:
            if name in a.skip or name not in notes:
                continue
            print(f'convergence {name} ...', file=sys.stderr)
            fn, _ = build()
            err = errors(fn, xs[sub], ys[sub], ref[sub])
            conv.append([name, what, err['max_abs'], err['median_abs']])
            results['implementations'][name]['fine_resolution_check'] = {
                'setting': what, 'inputs': 20, **err}
        print_table(['implementation', 'fine setting', 'max |err|', 'median |err|'], conv,
                    title='Cross-check: peers at a fine resolution, first 20 inputs '
                          '(-> 0 if configured as ours)')

    print('timing ours, vectorized ...', file=sys.stderr)
    vec = time_vector(ours, a.vector_points, a.vector_rounds, a.seed + 1)
    results['vectorized'] = vec
    print_table(['path', 'points', 'median us/point', 'min us/point', 'median ms total',
                 'max |vec - scalar|'],
                [['ours many()', vec['points'], vec['median_us_per_point'],
                  vec['min_us_per_point'], vec['median_ms_total'],
                  vec['max_abs_diff_vs_scalar']]],
                title=f'Vectorized path, {vec["rounds"]} rounds')

    checks = [('single call median', t_ours['median_us'], TARGET_SINGLE_US, 'us'),
              ('vectorized per point', vec['median_us_per_point'], TARGET_VECTOR_US, 'us')]
    print_table(['target', 'measured', 'limit', 'unit', 'met'],
                [[n, v, lim, u, 'yes' if v <= lim else 'NO'] for n, v, lim, u in checks],
                title='Targets')
    results['targets'] = {n: {'measured': v, 'limit': lim, 'met': v <= lim}
                          for n, v, lim, _ in checks}

    if a.profile or t_ours['median_us'] > TARGET_SINGLE_US:
        print('\ncProfile: 20000 single calls of ours')

        def run():
            for _ in range(100):
                for x, y in zip(xs, ys):
                    ours(x, y)
        profile(run)
    if a.profile or vec['median_us_per_point'] > TARGET_VECTOR_US:
        e, de = (np.asarray(v) for v in make_inputs(a.vector_points, a.seed + 1))
        print(f'\ncProfile: ours.many on {a.vector_points} points, 3 times')
        profile(lambda: [ours.many(e, de) for _ in range(3)])

    if a.json:
        write_json(a.json, results)
    return 0


if __name__ == '__main__':
    sys.exit(main())
