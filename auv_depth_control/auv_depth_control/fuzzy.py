"""Mamdani fuzzy inference with exact centroid defuzzification.

Two inputs, one output, a rule table of labels (rows: first input's sets, columns: second
input's sets). AND = min, implication = min (clipping), aggregation = max, centroid
defuzzification computed exactly: every membership function is piecewise linear, so the
aggregated output is piecewise linear and its area and first moment are integrated in closed
form, segment by segment (no sampling).

Fast path: when no point of the output universe lies inside three output supports (true for the
usual partitions, the paper's included), max(g_i, g_j) = g_i + g_j - min(g_i, g_j) turns the
integral of the aggregate into sums over single clipped sets and over precomputed overlaps of
pairs. Otherwise an envelope method over all breakpoints and crossings is used. Both are exact.

Inputs outside their universe are clipped to it. When no rule fires (only possible when the
input sets do not cover the universe, which validation refuses unless ``allow_gaps``), the
output is ``default_output`` (0.0 unless configured) and ``FuzzyResult.fired`` is False.
"""

from dataclasses import dataclass
import math

import numpy as np

from auv_depth_control.exceptions import ConfigError

__all__ = ['MembershipFunction', 'FuzzyVariable', 'MamdaniController', 'FuzzyResult',
           'MF_KINDS', 'paper_controller', 'PAPER_FUZZY', 'controller_from_dict',
           'envelope_centroid']

MF_KINDS = {'triangle': 3, 'trapezoid': 4, 'left_shoulder': 2, 'right_shoulder': 2}


class MembershipFunction:
    """A piecewise-linear membership function on a bounded universe.

    triangle (a, b, c), trapezoid (a, b, c, d), left_shoulder (b, c): 1 up to b, 0 from c,
    right_shoulder (a, b): 0 up to a, 1 from b. Held internally as a trapezoid (a, b, c, d)
    with shoulders reaching the universe bounds, and as a polyline of (x, mu) vertices.
    """

    __slots__ = ('kind', 'params', 'a', 'b', 'c', 'd', 'xs', 'ys')

    def __init__(self, kind, params, universe, name='mf'):
        if kind not in MF_KINDS:
            raise ConfigError(f'{name}: unknown membership function type {kind!r}, expected '
                              f'one of {sorted(MF_KINDS)}')
        params = [float(p) for p in params]
        if len(params) != MF_KINDS[kind]:
            raise ConfigError(f'{name}: {kind} needs {MF_KINDS[kind]} points, got {len(params)}')
        if not all(math.isfinite(p) for p in params):
            raise ConfigError(f'{name}: points must be finite, got {params}')
        if any(q < p for p, q in zip(params, params[1:])):
            raise ConfigError(f'{name}: points must be non-decreasing, got {params}')
        lo, hi = universe
        if params[0] < lo or params[-1] > hi:
            raise ConfigError(f'{name}: points {params} lie outside the universe [{lo}, {hi}]')
        if kind == 'triangle':
            a, b, d = params
            c = b
        elif kind == 'trapezoid':
            a, b, c, d = params
        elif kind == 'left_shoulder':
            a, b = lo, lo
            c, d = params
        else:
            a, b = params
            c, d = hi, hi
        if d <= a:
            raise ConfigError(f'{name}: {kind} has zero width, points {params}')
        self.kind, self.params = kind, tuple(params)
        self.a, self.b, self.c, self.d = a, b, c, d
        xs, ys = [a], [1.0 if a == b else 0.0]
        if b > a:
            xs.append(b)
            ys.append(1.0)
        if c > b:
            xs.append(c)
            ys.append(1.0)
        if d > c:
            xs.append(d)
            ys.append(0.0)
        self.xs, self.ys = tuple(xs), tuple(ys)

    def __call__(self, x):
        a, b, c, d = self.a, self.b, self.c, self.d
        if x < a or x > d:
            return 0.0
        if x < b:
            return (x - a) / (b - a)
        if x <= c:
            return 1.0
        return (d - x) / (d - c)

    def many(self, x):
        """Vectorized membership of an array ``x``."""
        a, b, c, d = self.a, self.b, self.c, self.d
        rise = np.where(x >= b, 1.0, (x - a) / (b - a) if b > a else 0.0)
        fall = np.where(x <= c, 1.0, (d - x) / (d - c) if d > c else 0.0)
        return np.clip(np.minimum(rise, fall), 0.0, 1.0)


class FuzzyVariable:
    """A named universe [lo, hi] with ordered labelled membership functions."""

    def __init__(self, name, universe, labels, kinds, points, require_cover=True):
        lo, hi = (float(u) for u in universe) if len(universe) == 2 else (None, None)
        if lo is None or not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
            raise ConfigError(f'{name}.universe: needs [lo, hi] with lo < hi, got '
                              f'{list(universe)}')
        labels, kinds = list(labels), list(kinds)
        if not labels:
            raise ConfigError(f'{name}.labels: at least one set is needed')
        if len(set(labels)) != len(labels):
            raise ConfigError(f'{name}.labels: duplicate labels in {labels}')
        if len(kinds) != len(labels):
            raise ConfigError(f'{name}.types: {len(kinds)} types for {len(labels)} labels')
        need = 0
        for kind in kinds:
            if kind not in MF_KINDS:
                raise ConfigError(f'{name}.types: unknown type {kind!r}, expected one of '
                                  f'{sorted(MF_KINDS)}')
            need += MF_KINDS[kind]
        points = [float(p) for p in points]
        if len(points) != need:
            raise ConfigError(f'{name}.points: the types need {need} points, got {len(points)}')
        self.name, self.universe, self.labels = name, (lo, hi), tuple(labels)
        self.sets = []
        i = 0
        for label, kind in zip(labels, kinds):
            n = MF_KINDS[kind]
            self.sets.append(MembershipFunction(kind, points[i:i + n], (lo, hi),
                                                f'{name}.points ({label})'))
            i += n
        if require_cover:
            self._check_cover()
        self.index = {label: k for k, label in enumerate(labels)}
        # Sets sorted by support start, for the scalar membership scan.
        self._scan = tuple((k, mf.a, mf.b, mf.c, mf.d) for k, mf in enumerate(self.sets))

    def _check_cover(self):
        lo, hi = self.universe
        # Open supports, plus closed plateaus at mu = 1; walk from lo and look for a gap.
        reach = lo
        covered_at_reach = any(mf(lo) > 0.0 for mf in self.sets)
        if not covered_at_reach:
            raise ConfigError(f'{self.name}.points: no set covers the universe bound {lo}')
        for mf in sorted(self.sets, key=lambda m: m.a):
            if mf.a > reach or (mf.a == reach and mf(reach) == 0.0 and
                                not any(m(reach) > 0.0 for m in self.sets)):
                raise ConfigError(f'{self.name}.points: the sets leave a gap at {reach} '
                                  f'(every input must belong to some set)')
            reach = max(reach, mf.d)
            if reach >= hi:
                break
        if reach < hi or not any(mf(hi) > 0.0 for mf in self.sets):
            raise ConfigError(f'{self.name}.points: the sets do not cover the universe up to '
                              f'{hi}')
        # A point where one set ends and the next starts, both at mu = 0, is a gap too.
        for mf in self.sets:
            x = mf.d
            if lo < x < hi and not any(m(x) > 0.0 for m in self.sets):
                raise ConfigError(f'{self.name}.points: the sets leave a gap at {x}')

    def clip(self, x):
        lo, hi = self.universe
        return lo if x < lo else hi if x > hi else x

    def memberships(self, x):
        """[(index, mu)] of the sets with mu > 0 at x (clipped to the universe)."""
        lo, hi = self.universe
        x = lo if x < lo else hi if x > hi else x
        out = []
        for k, a, b, c, d in self._scan:
            if x < a or x > d:
                continue
            if x < b:
                mu = (x - a) / (b - a)
            elif x <= c:
                mu = 1.0
            else:
                mu = (d - x) / (d - c)
            if mu > 0.0:
                out.append((k, mu))
        return out


def _clip_poly(xs, ys, h):
    """Area and first moment of min(h, polyline(xs, ys))."""
    area = moment = 0.0
    x0, y0 = xs[0], ys[0]
    for x1, y1 in zip(xs[1:], ys[1:]):
        dx = x1 - x0
        if dx > 0.0:
            if y0 <= h and y1 <= h:
                area += 0.5 * (y0 + y1) * dx
                moment += dx * (x0 * (2.0 * y0 + y1) + x1 * (y0 + 2.0 * y1)) / 6.0
            elif y0 >= h and y1 >= h:
                area += h * dx
                moment += 0.5 * h * (x1 * x1 - x0 * x0)
            else:
                xc = x0 + (h - y0) / (y1 - y0) * dx
                if y0 < h:   # rising through h: line on [x0, xc], flat on [xc, x1]
                    area += 0.5 * (y0 + h) * (xc - x0) + h * (x1 - xc)
                    moment += ((xc - x0) * (x0 * (2.0 * y0 + h) + xc * (y0 + 2.0 * h)) / 6.0
                               + 0.5 * h * (x1 * x1 - xc * xc))
                else:        # falling through h: flat on [x0, xc], line on [xc, x1]
                    area += h * (xc - x0) + 0.5 * (h + y1) * (x1 - xc)
                    moment += (0.5 * h * (xc * xc - x0 * x0)
                               + (x1 - xc) * (xc * (2.0 * h + y1) + x1 * (h + 2.0 * y1)) / 6.0)
        x0, y0 = x1, y1
    return area, moment


def _clip_poly_many(xs, ys, h):
    """Vectorized ``_clip_poly`` over an array of clip levels ``h``."""
    area = np.zeros_like(h)
    moment = np.zeros_like(h)
    for x0, x1, y0, y1 in zip(xs[:-1], xs[1:], ys[:-1], ys[1:]):
        dx = x1 - x0
        if dx <= 0.0:
            continue
        if y0 == y1:
            lvl = np.minimum(h, y0)
            area += lvl * dx
            moment += 0.5 * lvl * (x1 * x1 - x0 * x0)
            continue
        s = np.clip((h - y0) / (y1 - y0), 0.0, 1.0)
        xc = x0 + s * dx
        if y1 > y0:   # line on [x0, xc] (up to min(h, y1)), flat at h on [xc, x1]
            p, r, yp, yr = x0, xc, y0, y0 + s * (y1 - y0)
            fp, fr = xc, x1
        else:         # flat at h on [x0, xc], line on [xc, x1]
            p, r, yp, yr = xc, x1, y0 + s * (y1 - y0), y1
            fp, fr = x0, xc
        area += 0.5 * (yp + yr) * (r - p) + h * (fr - fp)
        moment += ((r - p) * (p * (2.0 * yp + yr) + r * (yp + 2.0 * yr)) / 6.0
                   + 0.5 * h * (fr * fr - fp * fp))
    return area, moment


def _as_trapezoid(xs, ys):
    """(a, b, c, d, p) if the polyline is a triangle or trapezoid of height p, else None."""
    if len(xs) == 3 and ys[0] == 0.0 and ys[2] == 0.0 and ys[1] > 0.0:
        return xs[0], xs[1], xs[1], xs[2], ys[1]
    if len(xs) == 4 and ys[0] == 0.0 and ys[3] == 0.0 and ys[1] == ys[2] > 0.0:
        return xs[0], xs[1], xs[2], xs[3], ys[1]
    return None


def _clip_trap(a, b, c, d, p, h):
    """Closed-form area and first moment of min(h, trapezoid (a, b, c, d) of height p)."""
    k = h if h < p else p
    t = k / p
    x1 = a + t * (b - a)
    x2 = d - t * (d - c)
    left = 0.5 * k * (x1 - a)
    right = 0.5 * k * (d - x2)
    return (left + k * (x2 - x1) + right,
            left * (a + (2.0 / 3.0) * (x1 - a)) + 0.5 * k * (x2 * x2 - x1 * x1)
            + right * (d - (2.0 / 3.0) * (d - x2)))


def _clip_trap_many(a, b, c, d, p, h):
    k = np.minimum(h, p)
    t = k / p
    x1 = a + t * (b - a)
    x2 = d - t * (d - c)
    left = 0.5 * k * (x1 - a)
    right = 0.5 * k * (d - x2)
    return (left + k * (x2 - x1) + right,
            left * (a + (2.0 / 3.0) * (x1 - a)) + 0.5 * k * (x2 * x2 - x1 * x1)
            + right * (d - (2.0 / 3.0) * (d - x2)))


class _Shape:
    """A piecewise-linear function prepared for clipped integration (closed form if possible)."""

    __slots__ = ('xs', 'ys', 'trap')

    def __init__(self, xs, ys):
        self.xs, self.ys = tuple(xs), tuple(ys)
        self.trap = _as_trapezoid(self.xs, self.ys)

    def clip(self, h):
        if self.trap is not None:
            return _clip_trap(*self.trap, h)
        return _clip_poly(self.xs, self.ys, h)

    def clip_many(self, h):
        if self.trap is not None:
            return _clip_trap_many(*self.trap, h)
        return _clip_poly_many(self.xs, self.ys, h)


def _poly_eval(xs, ys, x):
    if x <= xs[0]:
        return ys[0] if x == xs[0] else 0.0
    for x0, x1, y0, y1 in zip(xs[:-1], xs[1:], ys[:-1], ys[1:]):
        if x <= x1:
            return y0 if x1 == x0 else y0 + (y1 - y0) * (x - x0) / (x1 - x0)
    return ys[-1] if x == xs[-1] else 0.0


def _min_polyline(mf_i, mf_j):
    """Polyline of min(mu_i, mu_j) over the overlap of the two supports (None if none)."""
    lo, hi = max(mf_i.a, mf_j.a), min(mf_i.d, mf_j.d)
    if hi <= lo:
        return None
    pts = {lo, hi}
    pts.update(x for x in mf_i.xs + mf_j.xs if lo < x < hi)
    pts = sorted(pts)
    extra = []
    for x0, x1 in zip(pts[:-1], pts[1:]):
        di0 = _poly_eval(mf_i.xs, mf_i.ys, x0) - _poly_eval(mf_j.xs, mf_j.ys, x0)
        di1 = _poly_eval(mf_i.xs, mf_i.ys, x1) - _poly_eval(mf_j.xs, mf_j.ys, x1)
        if di0 * di1 < 0.0:
            extra.append(x0 + di0 / (di0 - di1) * (x1 - x0))
    pts = sorted(pts + extra)
    ys = [min(_poly_eval(mf_i.xs, mf_i.ys, x), _poly_eval(mf_j.xs, mf_j.ys, x)) for x in pts]
    return tuple(pts), tuple(ys)


def envelope_centroid(output_sets, strengths):
    """Exact centroid of max_k min(h_k, mu_k) by breakpoints and crossings (general method).

    Returns (area, moment). Used when three output supports overlap, and as a cross-check.
    """
    active = [(mf, h) for mf, h in zip(output_sets, strengths) if h > 0.0]
    if not active:
        return 0.0, 0.0
    pts = set()
    for mf, h in active:
        xs, ys = mf.xs, mf.ys
        pts.update(xs)
        for x0, x1, y0, y1 in zip(xs[:-1], xs[1:], ys[:-1], ys[1:]):
            if (y0 - h) * (y1 - h) < 0.0:
                pts.add(x0 + (h - y0) / (y1 - y0) * (x1 - x0))
    pts = sorted(pts)

    def g(k, x, side):
        """min(h_k, mu_k) just left (side < 0) or right (side > 0) of x: a set whose support
        starts or ends with a vertical edge (a == b or c == d) jumps there."""
        mf, h = active[k]
        if (side < 0 and x <= mf.xs[0]) or (side > 0 and x >= mf.xs[-1]):
            return 0.0
        return min(h, _poly_eval(mf.xs, mf.ys, x))

    # Add crossings between every pair of clipped sets inside each elementary interval.
    n = len(active)
    extra = []
    for x0, x1 in zip(pts[:-1], pts[1:]):
        vals0 = [g(k, x0, 1) for k in range(n)]
        vals1 = [g(k, x1, -1) for k in range(n)]
        for i in range(n):
            for j in range(i + 1, n):
                d0, d1 = vals0[i] - vals0[j], vals1[i] - vals1[j]
                if d0 * d1 < 0.0:
                    extra.append(x0 + d0 / (d0 - d1) * (x1 - x0))
    # The envelope as a polyline; a jump is two vertices at the same x (a segment of zero
    # width, which carries no area).
    xs, ys = [], []
    for x in sorted(set(pts).union(extra)):
        left = max(g(k, x, -1) for k in range(n))
        right = max(g(k, x, 1) for k in range(n))
        xs.append(x)
        ys.append(left)
        if right != left:
            xs.append(x)
            ys.append(right)
    return _clip_poly(xs, ys, 1.0)


@dataclass(frozen=True)
class FuzzyResult:
    output: float
    fired: bool
    memberships: tuple   # (list[(label, mu)] for input 1, same for input 2)
    strengths: dict      # output label -> aggregated firing strength (only > 0)


class MamdaniController:
    """Two-input Mamdani controller built from data and validated on construction."""

    def __init__(self, input1: FuzzyVariable, input2: FuzzyVariable, output: FuzzyVariable,
                 rules, default_output=0.0):
        rules = [list(r.split()) if isinstance(r, str) else list(r) for r in rules]
        if len(rules) != len(input1.labels) or any(len(r) != len(input2.labels)
                                                   for r in rules):
            shape = (len(rules), sorted({len(r) for r in rules}))
            raise ConfigError(f'rules: table must be {len(input1.labels)} rows x '
                              f'{len(input2.labels)} labels ({input1.name} x {input2.name}), '
                              f'got {shape[0]} rows of {shape[1]} labels')
        for i, row in enumerate(rules):
            for j, label in enumerate(row):
                if label not in output.index:
                    raise ConfigError(f'rules: row {i} ({input1.labels[i]}) column {j} names '
                                      f'unknown output label {label!r}, expected one of '
                                      f'{list(output.labels)}')
        default_output = float(default_output)
        if not math.isfinite(default_output):
            raise ConfigError('default_output: must be finite')
        self.input1, self.input2, self.output = input1, input2, output
        self.rules = tuple(tuple(r) for r in rules)
        self.default_output = default_output
        self._table = tuple(tuple(output.index[label] for label in row) for row in rules)
        self._out_shapes = tuple(_Shape(mf.xs, mf.ys) for mf in output.sets)
        n = len(output.sets)
        self._pairs = {}
        for i in range(n):
            for j in range(i + 1, n):
                poly = _min_polyline(output.sets[i], output.sets[j])
                if poly is not None:
                    self._pairs[(i, j)] = _Shape(*poly)
        self._fast = not _has_triple_overlap(output.sets)
        flat = [k for row in self._table for k in row]
        self._rule_rows = [np.array([r for r, k in enumerate(flat) if k == label], dtype=int)
                           for label in range(n)]

    def _strengths(self, x1, x2):
        m1 = self.input1.memberships(x1)
        m2 = self.input2.memberships(x2)
        table = self._table
        h = {}
        for i, mi in m1:
            row = table[i]
            for j, mj in m2:
                w = mi if mi < mj else mj
                k = row[j]
                if w > h.get(k, 0.0):
                    h[k] = w
        return m1, m2, h

    def _defuzzify(self, h):
        if not h:
            return None
        if self._fast:
            area = moment = 0.0
            shapes = self._out_shapes
            for k, hk in h.items():
                a, m = shapes[k].clip(hk)
                area += a
                moment += m
            if len(h) > 1:
                pairs = self._pairs
                for i in h:
                    for j in h:
                        if i < j:
                            shape = pairs.get((i, j))
                            if shape is not None:
                                hi, hj = h[i], h[j]
                                a, m = shape.clip(hi if hi < hj else hj)
                                area -= a
                                moment -= m
        else:
            strengths = [h.get(k, 0.0) for k in range(len(self.output.sets))]
            area, moment = envelope_centroid(self.output.sets, strengths)
        if area <= 1e-300:
            return None
        return moment / area

    def __call__(self, x1, x2):
        """Crisp output for crisp inputs (the control-loop call)."""
        _, _, h = self._strengths(x1, x2)
        y = self._defuzzify(h)
        return self.default_output if y is None else y

    def evaluate(self, x1, x2):
        """Crisp output with the intermediate results, for diagnostics and tests."""
        m1, m2, h = self._strengths(x1, x2)
        y = self._defuzzify(h)
        lab1, lab2, labo = self.input1.labels, self.input2.labels, self.output.labels
        return FuzzyResult(output=self.default_output if y is None else y, fired=y is not None,
                           memberships=([(lab1[i], m) for i, m in m1],
                                        [(lab2[j], m) for j, m in m2]),
                           strengths={labo[k]: v for k, v in sorted(h.items())})

    def many(self, x1, x2, chunk=4096):
        """Vectorized evaluation over arrays of inputs (same exact result as ``__call__``)."""
        x1 = np.clip(np.asarray(x1, float), *self.input1.universe)
        x2 = np.clip(np.asarray(x2, float), *self.input2.universe)
        shape = np.broadcast(x1, x2).shape
        x1, x2 = np.broadcast_to(x1, shape).ravel(), np.broadcast_to(x2, shape).ravel()
        out = np.empty(x1.size)
        for s in range(0, x1.size, chunk):   # chunks that stay in cache
            out[s:s + chunk] = self._many_chunk(x1[s:s + chunk], x2[s:s + chunk])
        return out.reshape(shape)

    def _many_chunk(self, x1, x2):
        n = x1.size
        mu1 = np.stack([mf.many(x1) for mf in self.input1.sets])
        mu2 = np.stack([mf.many(x2) for mf in self.input2.sets])
        w = np.minimum(mu1[:, None, :], mu2[None, :, :]).reshape(-1, n)
        h = np.zeros((len(self.output.sets), n))
        for k, rows in enumerate(self._rule_rows):
            if len(rows):
                np.max(w[rows], axis=0, out=h[k])
        if self._fast:
            area = np.zeros(n)
            moment = np.zeros(n)
            for k, sh in enumerate(self._out_shapes):
                a, m = sh.clip_many(h[k])
                area += a
                moment += m
            for (i, j), sh in self._pairs.items():
                a, m = sh.clip_many(np.minimum(h[i], h[j]))
                area -= a
                moment -= m
        else:
            am = np.array([envelope_centroid(self.output.sets, col) for col in h.T])
            area, moment = am[:, 0], am[:, 1]
        fired = area > 1e-300
        return np.where(fired, moment / np.where(fired, area, 1.0), self.default_output)


def _has_triple_overlap(sets):
    events = sorted([(mf.a, 1) for mf in sets] + [(mf.d, -1) for mf in sets],
                    key=lambda e: (e[0], e[1]))
    depth = 0
    for _, step in events:
        depth += step
        if depth >= 3:
            return True
    return False


def _tri_chain(peaks, half_width, lo, hi, shoulders):
    kinds, points = [], []
    for n, p in enumerate(peaks):
        p, half_width = round(p, 10), round(half_width, 10)
        if shoulders and n == 0:
            kinds.append('left_shoulder')
            points += [p, round(p + half_width, 10)]
        elif shoulders and n == len(peaks) - 1:
            kinds.append('right_shoulder')
            points += [round(p - half_width, 10), p]
        else:
            kinds.append('triangle')
            points += [round(p - half_width, 10), p, round(p + half_width, 10)]
    return kinds, points


_E_KINDS, _E_POINTS = _tri_chain([-4.0, -2.0, 0.0, 2.0, 4.0], 2.0, -4.0, 4.0, True)
_DE_KINDS, _DE_POINTS = _tri_chain([-3.0, -1.5, 0.0, 1.5, 3.0], 1.5, -3.0, 3.0, True)
_U_PEAKS = [round(-0.15 + 0.0375 * k, 10) for k in range(9)]
_U_KINDS, _U_POINTS = _tri_chain(_U_PEAKS, 0.0375, -0.1875, 0.1875, False)
_U_LABELS = ['NVB', 'NB', 'NM', 'NS', 'Z', 'PS', 'PM', 'PB', 'PVB']

# The paper's controller as data (membership functions and Table 2). The rule for
# e set i and de set j is output set i + j (indices from the middle), which reproduces the
# paper's worked example.
PAPER_FUZZY = {
    'e': {'universe': [-4.0, 4.0], 'labels': ['NB', 'NS', 'Z', 'PS', 'PB'],
          'types': _E_KINDS, 'points': _E_POINTS},
    'de': {'universe': [-3.0, 3.0], 'labels': ['NB', 'NS', 'Z', 'PS', 'PB'],
           'types': _DE_KINDS, 'points': _DE_POINTS},
    'u': {'universe': [-0.1875, 0.1875], 'labels': _U_LABELS,
          'types': _U_KINDS, 'points': _U_POINTS},
    'rules': [' '.join(_U_LABELS[i + j] for j in range(5)) for i in range(5)],
}


def controller_from_dict(cfg, default_output=0.0):
    """Build a controller from the ``PAPER_FUZZY``-shaped dictionary."""
    def var(name):
        v = cfg[name]
        return FuzzyVariable(name, v['universe'], v['labels'], v['types'], v['points'],
                             require_cover=name != 'u')
    return MamdaniController(var('e'), var('de'), var('u'), cfg['rules'], default_output)


def paper_controller():
    return controller_from_dict(PAPER_FUZZY)
