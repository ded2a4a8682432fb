"""Tests of the Mamdani fuzzy controller (auv_depth_control.fuzzy).

Families: worked example (the paper's e = 2.5, de = -0.5), exactness (the crisp output equals
an independent rational-arithmetic centroid written here), paths (scalar, vectorized and
general envelope paths agree), clipping, validation (bad tables raise ConfigError naming the
field), no rule fires (default output, no NaN).

The reference below does not use the module's code: membership functions are rebuilt from the
configuration dictionary, and the aggregated output max_k min(h_k, mu_k) is integrated exactly
with fractions.Fraction over breakpoints that include every vertex, every clip point and every
pairwise crossing. Floats convert to Fractions exactly, so the only difference left is the
module's floating-point rounding (~1e-17 on outputs of order 0.1); 1e-12 leaves a wide margin
and still catches any wrong formula.
"""

import copy
from fractions import Fraction

import numpy as np
from numpy.testing import assert_allclose
import pytest

from auv_depth_control.exceptions import ConfigError
from auv_depth_control.fuzzy import (
    controller_from_dict,
    FuzzyVariable,
    MamdaniController,
    paper_controller,
    PAPER_FUZZY,
)

EXACT = 1e-12

# --- independent exact reference -------------------------------------------------------------

_NPOINTS = {'triangle': 3, 'trapezoid': 4, 'left_shoulder': 2, 'right_shoulder': 2}


def _ref_trapezoid(kind, pts, universe):
    """(a, b, c, d) of a membership function from its documented definition, in rationals."""
    p = [Fraction(v) for v in pts]
    lo, hi = (Fraction(u) for u in universe)
    if kind == 'triangle':
        return p[0], p[1], p[1], p[2]
    if kind == 'trapezoid':
        return tuple(p)
    if kind == 'left_shoulder':        # 1 up to b, 0 from c
        return lo, lo, p[0], p[1]
    return p[0], p[1], hi, hi          # right_shoulder: 0 up to a, 1 from b


def _ref_mu(trap, x):
    a, b, c, d = trap
    if x < a or x > d:
        return Fraction(0)
    if x < b:
        return (x - a) / (b - a)
    if x <= c:
        return Fraction(1)
    return (d - x) / (d - c)


def _ref_variable(v):
    out, i = [], 0
    for label, kind in zip(v['labels'], v['types']):
        n = _NPOINTS[kind]
        out.append((label, _ref_trapezoid(kind, v['points'][i:i + n], v['universe'])))
        i += n
    return out


def _ref_strengths(cfg, e, de):
    """Aggregated firing strength per output label (AND = min, aggregation = max)."""
    rules = [r.split() if isinstance(r, str) else list(r) for r in cfg['rules']]
    xs = []
    for name, x in (('e', e), ('de', de)):
        lo, hi = (Fraction(u) for u in cfg[name]['universe'])
        xs.append(min(max(Fraction(x), lo), hi))
    h = {}
    for i, (_, t1) in enumerate(_ref_variable(cfg['e'])):
        for j, (_, t2) in enumerate(_ref_variable(cfg['de'])):
            w = min(_ref_mu(t1, xs[0]), _ref_mu(t2, xs[1]))
            if w > 0:
                h[rules[i][j]] = max(h.get(rules[i][j], Fraction(0)), w)
    return h


def _ref_centroid(cfg, h):
    """Exact centroid of g(x) = max_k min(h_k, mu_k(x)) on the output universe (None if 0)."""
    out = cfg['u']
    lo, hi = (Fraction(u) for u in out['universe'])
    active = [(t, h[label]) for label, t in _ref_variable(out) if h.get(label, 0) > 0]
    if not active:
        return None
    pts = {lo, hi}
    for (a, b, c, d), hk in active:
        pts.update((a, b, c, d))
        if b > a:
            pts.add(a + hk * (b - a))      # rising edge meets the clip level
        if d > c:
            pts.add(d - hk * (d - c))      # falling edge meets the clip level
    pts = sorted(x for x in pts if lo <= x <= hi)
    area = moment = Fraction(0)
    for x0, x1 in zip(pts, pts[1:]):
        # Each clipped set is linear on (x0, x1): take its line through two interior points
        # (this also handles vertical edges at the interval ends).
        p, q = x0 + (x1 - x0) / 3, x0 + 2 * (x1 - x0) / 3
        lines = []
        for trap, hk in active:
            yp, yq = min(hk, _ref_mu(trap, p)), min(hk, _ref_mu(trap, q))
            slope = (yq - yp) / (q - p)
            lines.append((slope, yp - slope * p))
        cuts = {x0, x1}
        for i, (m1, c1) in enumerate(lines):
            for m2, c2 in lines[i + 1:]:
                if m1 != m2:
                    xc = (c2 - c1) / (m1 - m2)
                    if x0 < xc < x1:
                        cuts.add(xc)
        cuts = sorted(cuts)
        for u0, u1 in zip(cuts, cuts[1:]):
            mid = (u0 + u1) / 2
            m, c = max(lines, key=lambda ln: ln[0] * mid + ln[1])
            area += m * (u1 ** 2 - u0 ** 2) / 2 + c * (u1 - u0)
            moment += m * (u1 ** 3 - u0 ** 3) / 3 + c * (u1 ** 2 - u0 ** 2) / 2
    return None if area == 0 else moment / area


def reference_output(cfg, e, de):
    return _ref_centroid(cfg, _ref_strengths(cfg, e, de))


# Output sets whose supports overlap three at a time (so the general envelope path is used),
# with a shoulder, a trapezoid and an asymmetric triangle.
TRIPLE = copy.deepcopy(PAPER_FUZZY)
TRIPLE['u'] = {
    'universe': [-1.0, 1.0], 'labels': ['NB', 'NS', 'Z', 'PS', 'PB'],
    'types': ['left_shoulder', 'triangle', 'trapezoid', 'triangle', 'right_shoulder'],
    'points': [-0.6, -0.2, -0.7, -0.3, 0.1, -0.4, -0.1, 0.1, 0.4, -0.1, 0.35, 0.7, 0.2, 0.6],
}
TRIPLE['rules'] = ['NB NB NS NS Z', 'NB NS NS Z PS', 'NS NS Z PS PB', 'NS Z PS PB PB',
                   'Z PS PB PB PB']


def _input_grid(n, seed):
    """Random inputs, partly outside the universes, plus vertices, bounds and zero."""
    rng = np.random.default_rng(seed)
    e = list(rng.uniform(-5.0, 5.0, n)) + [-4.0, -2.0, 0.0, 2.0, 4.0, 1.0, -3.0, 2.5]
    de = list(rng.uniform(-4.0, 4.0, n)) + [-3.0, -1.5, 0.0, 1.5, 3.0, 0.75, 0.0, -0.5]
    return np.array(e), np.array(de)


# --- worked example --------------------------------------------------------------------------

def test_worked_example_memberships():
    """e = 2.5, de = -0.5 gives e: PS 0.75, PB 0.25 and de: NS 1/3, Z 2/3, as in the paper."""
    r = paper_controller().evaluate(2.5, -0.5)
    e_mu, de_mu = (dict(m) for m in r.memberships)
    assert e_mu.keys() == {'PS', 'PB'} and de_mu.keys() == {'NS', 'Z'}
    assert_allclose([e_mu['PS'], e_mu['PB'], de_mu['NS'], de_mu['Z']],
                    [0.75, 0.25, 1 / 3, 2 / 3], rtol=0, atol=1e-15)


def test_worked_example_strengths():
    """Strengths are Z 1/3, PS 2/3, PM 1/4: the two PS rules (2/3 and 1/4) aggregate by max."""
    rules = [r.split() for r in PAPER_FUZZY['rules']]
    e_idx = {k: i for i, k in enumerate(PAPER_FUZZY['e']['labels'])}
    de_idx = {k: i for i, k in enumerate(PAPER_FUZZY['de']['labels'])}
    assert rules[e_idx['PS']][de_idx['Z']] == 'PS'       # min(0.75, 2/3) = 2/3
    assert rules[e_idx['PB']][de_idx['NS']] == 'PS'      # min(0.25, 1/3) = 1/4
    assert rules[e_idx['PS']][de_idx['NS']] == 'Z'
    assert rules[e_idx['PB']][de_idx['Z']] == 'PM'
    r = paper_controller().evaluate(2.5, -0.5)
    assert r.fired
    assert r.strengths.keys() == {'Z', 'PS', 'PM'}
    assert_allclose([r.strengths['Z'], r.strengths['PS'], r.strengths['PM']],
                    [1 / 3, 2 / 3, 1 / 4], rtol=0, atol=1e-15)


def test_worked_example_crisp_output_is_the_exact_centroid():
    """The crisp output at (2.5, -0.5) equals the exact rational centroid (1e-12)."""
    ref = reference_output(PAPER_FUZZY, 2.5, -0.5)
    h = _ref_strengths(PAPER_FUZZY, 2.5, -0.5)
    assert h == {'Z': Fraction(1, 3), 'PS': Fraction(2, 3), 'PM': Fraction(1, 4)}
    c = paper_controller()
    assert_allclose(c(2.5, -0.5), float(ref), rtol=0, atol=EXACT)
    assert_allclose(c.evaluate(2.5, -0.5).output, float(ref), rtol=0, atol=EXACT)


# --- exactness -------------------------------------------------------------------------------

def test_paper_controller_matches_reference_on_random_inputs():
    """On random inputs (some outside the universes) the output equals the exact centroid."""
    c = paper_controller()
    e, de = _input_grid(150, seed=1)
    got = [c(x1, x2) for x1, x2 in zip(e, de)]
    ref = [float(reference_output(PAPER_FUZZY, x1, x2)) for x1, x2 in zip(e, de)]
    assert_allclose(got, ref, rtol=0, atol=EXACT)


def test_triple_overlap_uses_envelope_path_and_matches_reference():
    """Output sets overlapping three at a time use the envelope path and stay exact."""
    c = controller_from_dict(TRIPLE)
    assert c._fast is False
    e, de = _input_grid(120, seed=2)
    got = [c(x1, x2) for x1, x2 in zip(e, de)]
    ref = [float(reference_output(TRIPLE, x1, x2)) for x1, x2 in zip(e, de)]
    assert_allclose(got, ref, rtol=0, atol=EXACT)
    assert_allclose(c.many(e, de), got, rtol=0, atol=EXACT)


# --- paths -----------------------------------------------------------------------------------

def test_vectorized_many_equals_scalar_path():
    """many() over arrays gives the scalar __call__ result element by element (1e-12)."""
    c = paper_controller()
    assert c._fast is True     # the paper's partition has no triple overlap
    e, de = _input_grid(3000, seed=3)
    scalar = np.array([c(x1, x2) for x1, x2 in zip(e, de)])
    assert_allclose(c.many(e, de), scalar, rtol=0, atol=EXACT)
    # Broadcasting and shape: a column of e against a row of de.
    grid = c.many(e[:7, None], de[None, :5])
    assert grid.shape == (7, 5)
    assert_allclose(grid[3, 4], c(e[3], de[4]), rtol=0, atol=EXACT)


def test_general_envelope_path_equals_fast_path():
    """Forcing the general envelope method (_fast = False) changes no output (1e-12)."""
    fast = paper_controller()
    slow = paper_controller()
    slow._fast = False
    e, de = _input_grid(300, seed=4)
    want = np.array([fast(x1, x2) for x1, x2 in zip(e, de)])
    assert_allclose([slow(x1, x2) for x1, x2 in zip(e, de)], want, rtol=0, atol=EXACT)
    assert_allclose(slow.many(e, de), want, rtol=0, atol=EXACT)


# --- clipping --------------------------------------------------------------------------------

@pytest.mark.parametrize('outside,inside', [
    ((100.0, 0.0), (4.0, 0.0)),
    ((-100.0, 0.7), (-4.0, 0.7)),
    ((1.3, 50.0), (1.3, 3.0)),
    ((-9.0, -9.0), (-4.0, -3.0)),
])
def test_inputs_beyond_the_universe_are_clipped(outside, inside):
    """An input beyond its universe gives the output at the universe bound."""
    c = paper_controller()
    assert c(*outside) == c(*inside)
    assert c.many(np.array([outside[0]]), np.array([outside[1]]))[0] == \
        pytest.approx(c(*inside), abs=EXACT)


def test_output_is_odd_and_saturates():
    """The paper's table is antisymmetric: F(-e, -de) = -F(e, de); F(4, 3) is the top peak."""
    c = paper_controller()
    e, de = _input_grid(200, seed=5)
    assert_allclose(c.many(-e, -de), -c.many(e, de), rtol=0, atol=EXACT)
    # Only PB x PB -> PVB fires; the clipped triangle's centroid is its peak 0.15.
    assert c(4.0, 3.0) == pytest.approx(0.15, abs=EXACT)


# --- validation ------------------------------------------------------------------------------

def _modified(path, value):
    cfg = copy.deepcopy(PAPER_FUZZY)
    node = cfg
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return cfg


E_POINTS = PAPER_FUZZY['e']['points']   # NB(2) NS(3) Z(3) PS(3) PB(2)


@pytest.mark.parametrize('path,value,field', [
    (('rules', 2), 'NM NS XX PS PM', r'^rules:.*XX'),
    (('rules',), PAPER_FUZZY['rules'][:4], '^rules:'),
    (('rules', 1), 'NB NM NS Z PS PS', '^rules:'),
    (('e', 'points'), E_POINTS[:8] + [0.0, 3.0, 2.0] + E_POINTS[11:], r'^e\.points \(PS\)'),
    (('e', 'points'), E_POINTS[:-1], r'^e\.points'),
    (('e', 'universe'), [4.0, -4.0], r'^e\.universe'),
    (('e', 'universe'), [1.0, 1.0], r'^e\.universe'),
    (('de', 'universe'), [-2.0, 2.0], r'^de\.points.*outside'),
    # NS ends at -1 and Z starts at 0: no set covers (-1, 0).
    (('e', 'points'), E_POINTS[:2] + [-4.0, -2.0, -1.0, 0.0, 1.0, 2.0] + E_POINTS[8:],
     r'^e\.points.*gap'),
    # NS ends at 0 where Z and PS start: mu = 0 for every set at 0.
    (('e', 'points'), E_POINTS[:2] + [-4.0, -2.0, 0.0, 0.0, 1.0, 2.0] + E_POINTS[8:],
     r'^e\.points.*gap'),
    (('e', 'types'), ['left_shoulder', 'triangle', 'blob', 'triangle', 'right_shoulder'],
     r'^e\.types'),
    (('de', 'labels'), ['NB', 'NS', 'Z', 'Z', 'PB'], r'^de\.labels'),
    (('u', 'points'), PAPER_FUZZY['u']['points'][:-1] + [0.5], r'^u\.points.*outside'),
])
def test_invalid_tables_raise_config_error_naming_the_field(path, value, field):
    """Each malformed table raises ConfigError (a ValueError) whose message names the field."""
    with pytest.raises(ConfigError, match=field):
        controller_from_dict(_modified(path, value))


def test_gaps_are_allowed_in_the_output_variable_only():
    """The output variable may leave gaps (its sets are only clipped and integrated)."""
    pts = PAPER_FUZZY['u']['points']
    # Every triangle narrowed to half its width around its peak: gaps between the sets.
    narrow = []
    for k in range(0, len(pts), 3):
        a, b, c = pts[k:k + 3]
        narrow += [b - 0.5 * (b - a), b, b + 0.5 * (c - b)]
    cfg = _modified(('u', 'points'), narrow)
    c = controller_from_dict(cfg)
    assert_allclose(c(2.5, -0.5), float(reference_output(cfg, 2.5, -0.5)), atol=EXACT, rtol=0)


# --- no rule fires ---------------------------------------------------------------------------

# Two shoulders that cover both bounds but leave (-1, 1) uncovered.
GAPPY_E = ([-4.0, 4.0], ['N', 'P'], ['left_shoulder', 'right_shoulder'], [-2.0, -1.0, 1.0, 2.0])


def _gappy_controller(default_output):
    e = FuzzyVariable('e', *GAPPY_E, require_cover=False)
    de = FuzzyVariable('de', [-1.0, 1.0], ['Z'], ['trapezoid'], [-1.0, -1.0, 1.0, 1.0])
    u = FuzzyVariable('u', [-1.0, 1.0], ['A', 'B'], ['triangle', 'triangle'],
                      [-1.0, -0.5, 0.0, 0.0, 0.5, 1.0], require_cover=False)
    return MamdaniController(e, de, u, [['A'], ['B']], default_output=default_output)


def test_gap_in_an_input_is_refused_when_cover_is_required():
    """The same gappy input variable is refused with require_cover (the default)."""
    with pytest.raises(ConfigError, match=r'^e\.points.*gap'):
        FuzzyVariable('e', *GAPPY_E)


def test_no_rule_fires_gives_default_output():
    """In an input gap no rule fires: default_output, fired False, no exception and no NaN."""
    c = _gappy_controller(0.123)
    r = c.evaluate(0.0, 0.2)
    assert (r.output, r.fired, r.strengths) == (0.123, False, {})
    assert c(0.0, 0.2) == 0.123
    out = c.many(np.array([0.0, -0.99, 0.5, 2.0]), np.array([0.2, 0.0, -1.0, 0.0]))
    assert np.all(np.isfinite(out))
    assert_allclose(out[:3], 0.123, rtol=0, atol=0)
    # Where a rule fires, the default is not used: P at e = 2 gives set B's centroid 0.5.
    assert out[3] == pytest.approx(0.5, abs=EXACT)
    assert c.evaluate(2.0, 0.0).fired


def test_non_finite_default_output_is_refused():
    """default_output must be finite."""
    with pytest.raises(ConfigError, match='^default_output'):
        _gappy_controller(float('nan'))
