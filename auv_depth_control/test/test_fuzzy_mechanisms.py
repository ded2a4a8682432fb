"""The fuzzy controller's exact integrations agree on every set shape (auv_depth_control.fuzzy).

Families: fast path against envelope (random output partitions with triangles, right-angled
triangles, trapezoids and shoulders, random rule tables, random inputs: the fast closed form,
the general envelope method and the vectorized path give the same centroid), both against a
numeric integral (a dense midpoint-rule centroid of max_k min(h_k, mu_k), independent of the
module's integration, 1e-6), path choice (no triple overlap: fast; triple overlap: envelope),
memberships (scalar, vectorized and scan memberships equal the documented definition of every
shape), chunks, validation of variables.

Every breakpoint lies on a multiple of 1/64 of the universe [-1, 1], so coincident points
(vertical edges, plateaus of zero width, supports that touch) come up often.
"""

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
from numpy.testing import assert_allclose
import pytest

from auv_depth_control.exceptions import ConfigError
from auv_depth_control.fuzzy import (
    envelope_centroid,
    FuzzyVariable,
    MamdaniController,
    paper_controller,
    PAPER_FUZZY,
)

EXACT = 1e-12
GRID = 64                    # breakpoints on multiples of 1 / GRID
SETTINGS = settings(max_examples=120, deadline=None, derandomize=True, database=None)


def _q(k):
    return k / GRID


@st.composite
def chain(draw):
    """(kinds, points) of 2..6 output sets on [-1, 1], no point inside three supports.

    Set k's support [s_k, e_k] has s_k in [t_k, t_k+1) and e_k in (t_k+1, t_k+2] for strictly
    increasing t, so only neighbours overlap. The first set may be a left shoulder and the last
    a right shoulder; the others are triangles (peak anywhere in the support, ends included)
    or trapezoids.
    """
    n = draw(st.integers(2, 6))
    t = sorted(draw(st.sets(st.integers(-GRID, GRID), min_size=n + 2, max_size=n + 2)))
    left = draw(st.booleans())
    right = draw(st.booleans())
    if left:
        t[0] = -GRID
    if right:
        t[-1] = GRID
    kinds, points = [], []
    for k in range(n):
        s = t[k] if (left and k == 0) else draw(st.integers(t[k], t[k + 1] - 1))
        e = t[k + 2] if (right and k == n - 1) else draw(st.integers(t[k + 1] + 1, t[k + 2]))
        if left and k == 0:
            kinds.append('left_shoulder')
            points += [_q(draw(st.integers(s, e - 1))), _q(e)]
        elif right and k == n - 1:
            kinds.append('right_shoulder')
            points += [_q(s), _q(draw(st.integers(s + 1, e)))]
        elif draw(st.booleans()):
            kinds.append('triangle')
            points += [_q(s), _q(draw(st.integers(s, e))), _q(e)]
        else:
            b, c = sorted(draw(st.lists(st.integers(s, e), min_size=2, max_size=2)))
            kinds.append('trapezoid')
            points += [_q(s), _q(b), _q(c), _q(e)]
    return kinds, points


@st.composite
def any_sets(draw):
    """(kinds, points) of 2..5 output sets of any shape anywhere (triple overlaps allowed)."""
    kinds, points = [], []
    for _ in range(draw(st.integers(2, 5))):
        kind = draw(st.sampled_from(['triangle', 'trapezoid', 'left_shoulder',
                                     'right_shoulder']))
        if kind == 'left_shoulder':
            d = draw(st.integers(-GRID + 1, GRID))
            p = [draw(st.integers(-GRID, d)), d]
        elif kind == 'right_shoulder':
            a = draw(st.integers(-GRID, GRID - 1))
            p = [a, draw(st.integers(a, GRID))]
        else:
            a = draw(st.integers(-GRID, GRID - 1))
            d = draw(st.integers(a + 1, GRID))
            inner = sorted(draw(st.lists(st.integers(a, d), min_size=1 + (kind == 'trapezoid'),
                                         max_size=1 + (kind == 'trapezoid'))))
            p = [a, *inner, d]
        kinds.append(kind)
        points += [_q(v) for v in p]
    return kinds, points


def _output(kinds, points):
    labels = [f'S{k}' for k in range(len(kinds))]
    return FuzzyVariable('u', [-1.0, 1.0], labels, kinds, points, require_cover=False)


def _controller(out, table):
    """The paper's e and de partitions with a 5 x 5 rule table of output set indices."""
    e, de = PAPER_FUZZY['e'], PAPER_FUZZY['de']
    v1 = FuzzyVariable('e', e['universe'], e['labels'], e['types'], e['points'])
    v2 = FuzzyVariable('de', de['universe'], de['labels'], de['types'], de['points'])
    rules = [[out.labels[table[5 * i + j]] for j in range(5)] for i in range(5)]
    return MamdaniController(v1, v2, out, rules)


def _numeric_centroid(out, strengths):
    """Midpoint-rule centroid of max_k min(h_k, mu_k) on 2^16 cells of [-1, 1].

    The cells' edges include every breakpoint (multiples of 1 / 64), so vertical edges fall on
    cell edges and linear pieces integrate exactly; only the cells holding a clip point or a
    crossing carry an error, O(cell^2): about 1e-8 on the centroid.
    """
    n = 2 ** 16
    x = -1.0 + (np.arange(n) + 0.5) * (2.0 / n)
    g = np.zeros_like(x)
    for mf, h in zip(out.sets, strengths):
        if h > 0.0:
            g = np.maximum(g, np.minimum(h, mf.many(x)))
    area = g.sum()
    return None if area == 0.0 else float((g * x).sum() / area)


NUMERIC = 1e-6


tables = st.lists(st.integers(0, 5), min_size=25, max_size=25)
inputs = st.lists(st.tuples(st.floats(-4.5, 4.5), st.floats(-3.5, 3.5)), min_size=1,
                  max_size=6)


# --- fast path against envelope --------------------------------------------------------------

@SETTINGS
@given(sets=chain(), table=tables, xs=inputs)
def test_fast_path_equals_envelope_on_random_tables(sets, table, xs):
    """No triple overlap: the fast path is used, and the envelope method, the vectorized path
    (both methods) and the scalar call give the same crisp output (1e-12)."""
    out = _output(*sets)
    table = [k % len(out.sets) for k in table]
    fast = _controller(out, table)
    assert fast._fast is True
    slow = _controller(out, table)
    slow._fast = False
    x1, x2 = np.array(xs).T
    want = np.array([slow(a, b) for a, b in zip(x1, x2)])
    assert_allclose([fast(a, b) for a, b in zip(x1, x2)], want, rtol=0, atol=EXACT)
    assert_allclose(fast.many(x1, x2), want, rtol=0, atol=EXACT)
    assert_allclose(slow.many(x1, x2), want, rtol=0, atol=EXACT)


@SETTINGS
@given(sets=chain(), data=st.data())
def test_fast_path_equals_envelope_for_any_strengths(sets, data):
    """Whatever the firing strengths of the output sets (any subset, any level in (0, 1]),
    the fast path's area and moment equal the envelope method's (1e-12)."""
    out = _output(*sets)
    c = _controller(out, [0] * 25)
    n = len(out.sets)
    h = {}
    for k in range(n):
        level = data.draw(st.sampled_from([0.0, 1.0, 0.5, 0.25]) | st.floats(1e-3, 1.0))
        if level > 0.0:
            h[k] = level
    got = c._defuzzify(dict(h))
    area, moment = envelope_centroid(out.sets, [h.get(k, 0.0) for k in range(n)])
    if area <= 1e-300:
        assert got is None
    else:
        assert got == pytest.approx(moment / area, abs=EXACT)
    if h:
        num = _numeric_centroid(out, [h.get(k, 0.0) for k in range(n)])
        assert got == pytest.approx(num, abs=NUMERIC)


# --- against a numeric integral --------------------------------------------------------------

@SETTINGS
@given(sets=any_sets(), data=st.data())
def test_both_paths_match_a_numeric_centroid(sets, data):
    """For sets of any shape and overlap, the crisp output is the centroid of the clipped,
    aggregated sets as a dense numeric integral computes it (1e-6 on a universe of width 2)."""
    out = _output(*sets)
    n = len(out.sets)
    table = data.draw(st.lists(st.integers(0, n - 1), min_size=25, max_size=25))
    c = _controller(out, table)
    for x1, x2 in data.draw(inputs):
        r = c.evaluate(x1, x2)
        strengths = [r.strengths.get(label, 0.0) for label in out.labels]
        num = _numeric_centroid(out, strengths)
        assert r.fired and num is not None
        assert r.output == pytest.approx(num, abs=NUMERIC)
        assert c.many(np.array([x1]), np.array([x2]))[0] == pytest.approx(r.output, abs=EXACT)


# --- path choice -----------------------------------------------------------------------------

@pytest.mark.parametrize('kinds,points,fast', [
    (['triangle', 'triangle'], [-1.0, -0.5, 0.0, 0.0, 0.5, 1.0], True),      # touch at 0
    (['triangle'] * 3, [-1.0, -0.5, 0.1, -0.2, 0.0, 0.2, -0.1, 0.5, 1.0], False),
    (['left_shoulder', 'trapezoid', 'right_shoulder'],
     [-0.5, 0.0, -0.25, 0.0, 0.25, 0.5, 0.0, 0.5], True),
    (['left_shoulder', 'trapezoid', 'right_shoulder'],
     [-0.5, 0.1, -0.25, 0.0, 0.25, 0.5, 0.0, 0.5], False),                  # 3 at 0.05
])
def test_fast_path_is_chosen_exactly_without_a_triple_overlap(kinds, points, fast):
    """The fast path is used iff no point of the universe lies inside three supports."""
    out = _output(kinds, points)
    assert _controller(out, [0] * 25)._fast is fast


def test_envelope_handles_a_vertical_edge_inside_another_set():
    """Regression: a right-angled triangle starting (mu jumps 0 -> 1) inside another set's
    support. Exact answer by hand in units of 1/64: 1 -> 0.5 on [1, 2], then 1 -> 0 on [2, 4]:
    area 7/4, moment 15/4, centroid 15/7 (the envelope method used to join the jump to the
    previous vertex by a line and returned 0.03330 instead of 15/448 = 0.033482)."""
    out = _output(['left_shoulder', 'triangle', 'triangle'],
                  [0.0, _q(2), _q(1), _q(1), _q(3), _q(2), _q(2), _q(4)])
    area, moment = envelope_centroid(out.sets, [0.0, 1.0, 1.0])
    assert area == pytest.approx(1.75 / GRID, rel=1e-14)
    assert moment / area == pytest.approx(15.0 / 448.0, rel=1e-14)
    assert _controller(out, [0] * 25)._defuzzify({1: 1.0, 2: 1.0}) == \
        pytest.approx(15.0 / 448.0, rel=1e-14)


# --- memberships -----------------------------------------------------------------------------

def _ref_mu(kind, p, x, lo=-1.0, hi=1.0):
    """Membership by the documented definition of each kind (independent of the module)."""
    if kind == 'left_shoulder':
        b, c = p
        return 1.0 if x <= b else 0.0 if x >= c else (c - x) / (c - b)
    if kind == 'right_shoulder':
        a, b = p
        return 1.0 if x >= b else 0.0 if x <= a else (x - a) / (b - a)
    a, b, c, d = (p[0], p[1], p[1], p[2]) if kind == 'triangle' else p
    if x < a or x > d:
        return 0.0
    if x < b:
        return (x - a) / (b - a)
    return 1.0 if x <= c else (d - x) / (d - c)


@SETTINGS
@given(sets=any_sets())
def test_scalar_vector_and_scan_memberships_agree_with_the_definition(sets):
    """For every shape (vertical edges included) mu(x), mu.many(x) and the variable's scan
    memberships(x) equal the documented definition on a grid that hits every breakpoint."""
    kinds, points = sets
    out = _output(kinds, points)
    x = np.linspace(-1.0, 1.0, 4 * GRID + 1)
    i = 0
    for k, (kind, mf) in enumerate(zip(kinds, out.sets)):
        n = {'triangle': 3, 'trapezoid': 4}.get(kind, 2)
        want = [_ref_mu(kind, points[i:i + n], v) for v in x]
        i += n
        assert [mf(v) for v in x] == pytest.approx(want, abs=1e-15)
        assert_allclose(mf.many(x), want, rtol=0, atol=1e-15)
        scan = [dict(out.memberships(v)).get(k, 0.0) for v in x]
        assert scan == pytest.approx(want, abs=1e-15)
    # Beyond the universe the scan clips the input to it.
    assert out.memberships(-7.0) == out.memberships(-1.0)
    assert out.memberships(7.0) == out.memberships(1.0)


def test_vectorized_path_across_chunks():
    """many() splits long inputs into chunks: the result does not depend on the chunk size."""
    c = paper_controller()
    rng = np.random.default_rng(9)
    e, de = rng.uniform(-5.0, 5.0, 50), rng.uniform(-4.0, 4.0, 50)
    want = np.array([c(a, b) for a, b in zip(e, de)])
    for chunk in (1, 7, 49, 50, 4096):
        assert_allclose(c.many(e, de, chunk=chunk), want, rtol=0, atol=EXACT)


# --- validation ------------------------------------------------------------------------------

@pytest.mark.parametrize('args,field', [
    ((['u'], [0.0, 1.0, 2.0], ['A'], ['triangle'], [0.0, 1.0, 2.0]), r'^u\.universe'),
    ((['u'], [0.0, float('inf')], ['A'], ['triangle'], [0.0, 1.0, 2.0]), r'^u\.universe'),
    ((['u'], [0.0, 2.0], [], [], []), r'^u\.labels'),
    ((['u'], [0.0, 2.0], ['A'], ['triangle', 'triangle'], [0.0, 1.0, 2.0]), r'^u\.types'),
    ((['u'], [0.0, 2.0], ['A'], ['triangle'], [0.0, 1.0]), r'^u\.points'),
    ((['u'], [0.0, 2.0], ['A'], ['blob'], [0.0, 1.0]), r'^u\.types'),
    ((['u'], [0.0, 2.0], ['A'], ['triangle'], [0.0, float('nan'), 2.0]), r'^u\.points.*finite'),
    ((['u'], [0.0, 2.0], ['A'], ['triangle'], [1.0, 1.0, 1.0]), r'^u\.points.*zero width'),
    ((['u'], [0.0, 2.0], ['A'], ['trapezoid'], [0.0, 1.5, 1.0, 2.0]), r'^u\.points.*decreasing'),
    ((['u'], [0.0, 2.0], ['A'], ['triangle'], [-0.5, 1.0, 2.0]), r'^u\.points.*outside'),
])
def test_invalid_variables_are_refused(args, field):
    """Each malformed variable (universe, labels, types, point counts, points) raises
    ConfigError naming the field."""
    name, universe, labels, kinds, points = args
    with pytest.raises(ConfigError, match=field):
        FuzzyVariable(name[0], universe, labels, kinds, points, require_cover=False)


def test_default_output_is_a_float():
    """default_output is converted to float and returned when no rule fires."""
    e = FuzzyVariable('e', [-4.0, 4.0], ['N', 'P'], ['left_shoulder', 'right_shoulder'],
                      [-2.0, -1.0, 1.0, 2.0], require_cover=False)
    de = FuzzyVariable('de', [-1.0, 1.0], ['Z'], ['trapezoid'], [-1.0, -1.0, 1.0, 1.0])
    u = FuzzyVariable('u', [-1.0, 1.0], ['A'], ['triangle'], [-1.0, 0.0, 1.0],
                      require_cover=False)
    c = MamdaniController(e, de, u, [['A'], ['A']], default_output=2)
    assert c.default_output == 2.0 and isinstance(c.default_output, float)
    assert c(0.0, 0.0) == 2.0


def test_memberships_list_only_the_sets_that_hold_the_input():
    """At a breakpoint the sets whose membership is 0 there are not listed (e = 2: PS only,
    although Z ends and PB starts there)."""
    r = paper_controller().evaluate(2.0, -1.5)
    assert r.memberships == ([('PS', 1.0)], [('NS', 1.0)])
    assert r.strengths == {'Z': 1.0}            # PS x NS -> Z


def test_rules_are_kept_as_label_tuples():
    """The controller keeps its rule table as tuples of output labels (strings split)."""
    c = paper_controller()
    assert c.rules == tuple(tuple(r.split()) for r in PAPER_FUZZY['rules'])
    assert c.rules[2][2] == 'Z'


def test_default_output_defaults_to_zero():
    """Without default_output, an input where no rule fires gives 0.0."""
    e = FuzzyVariable('e', [-4.0, 4.0], ['N', 'P'], ['left_shoulder', 'right_shoulder'],
                      [-2.0, -1.0, 1.0, 2.0], require_cover=False)
    de = FuzzyVariable('de', [-1.0, 1.0], ['Z'], ['trapezoid'], [-1.0, -1.0, 1.0, 1.0])
    u = FuzzyVariable('u', [-1.0, 1.0], ['A'], ['triangle'], [-0.5, 0.5, 1.0],
                      require_cover=False)
    c = MamdaniController(e, de, u, [['A'], ['A']])
    assert c(0.0, 0.0) == 0.0 and c.default_output == 0.0
    assert c.many(np.array([0.0]), np.array([0.0]))[0] == 0.0


def test_paper_universes_are_the_outer_supports():
    """The paper's universes: e in [-4, 4], de in [-3, 3], u in [-0.1875, 0.1875], each the
    span of its outermost sets (shoulders reach the bounds, the outer u triangles end there)."""
    assert PAPER_FUZZY['e']['universe'] == [-4.0, 4.0]
    assert PAPER_FUZZY['de']['universe'] == [-3.0, 3.0]
    assert PAPER_FUZZY['u']['universe'] == [-0.1875, 0.1875]
    u = paper_controller().output
    assert (u.sets[0].a, u.sets[-1].d) == (-0.1875, 0.1875)


def test_variable_clip_limits_to_the_universe():
    """FuzzyVariable.clip maps an input beyond the universe to its bound, inside unchanged."""
    v = paper_controller().input1
    assert (v.clip(-9.0), v.clip(-4.0), v.clip(1.25), v.clip(4.0), v.clip(9.0)) == \
        (-4.0, -4.0, 1.25, 4.0, 4.0)
