"""The arithmetic backends the control laws are written against: Python floats or numpy arrays.

Every control law (``Pid``, ``LeadCompensator``, ``ReferenceModel``, ``DepthObserver``, the
fuzzy outer loop and ``DualLoopController``) is written once, on an ``ops`` namespace: with
``SCALAR`` its state and signals are Python floats (the node's step: a few microseconds, no
numpy call on the hot path), with ``ARRAY`` they are numpy arrays of shape (cases,) and one
step advances every case of a batched study together. A data-dependent branch is written as
``ops.where(cond, a, b)`` (both sides are computed, then one is chosen per element), a clamp as
``ops.clip``; structural branches (configuration flags, first step) stay plain ``if``s, the
same for every case.

The two backends give the same numbers operation for operation: ``where`` picks, it does not
compute; ``minimum``/``maximum`` are ``min``/``max`` of two finite floats, so a batched run
equals the scalar run of each case (the robustness tests hold them equal to 1e-9; in practice
they agree to the bit except the sign of a zero).
"""

import math

import numpy as np

__all__ = ['SCALAR', 'ARRAY', 'ops_for']

_isfinite = math.isfinite


def _where(c, a, b):
    return a if c else b


def _clip(x, lo, hi):
    return lo if x < lo else hi if x > hi else x


def _sqrt(x):
    # where() computes both sides: the side not chosen may be negative.
    return math.sqrt(x) if x > 0.0 else 0.0


def _clamp(x, lo, hi):
    # min(max(x, lo), hi) spelled out without the two builtin calls (the same comparisons in
    # the same order: max keeps its first argument unless the second is greater, min unless
    # the second is less; so also the same for a NaN and when lo and hi cross).
    t = lo if lo > x else x
    return hi if hi < t else t


class _Scalar:
    """Python floats and bools."""

    array = False
    where = staticmethod(_where)
    minimum = staticmethod(min)
    maximum = staticmethod(max)
    clip = staticmethod(_clip)
    clamp = staticmethod(_clamp)
    abs = staticmethod(abs)
    sqrt = staticmethod(_sqrt)
    exp = staticmethod(math.exp)
    copysign = staticmethod(math.copysign)
    isfinite = staticmethod(math.isfinite)

    @staticmethod
    def all_finite(*xs):
        # A NaN or an infinity propagates into the sum; only a sum that overflows from finite
        # values needs the element-wise check.
        return _isfinite(sum(xs)) or all(map(_isfinite, xs))

    @staticmethod
    def asfloat(x):
        return float(x)

    @staticmethod
    def zeros_like(x):
        return 0.0

    @staticmethod
    def and_(a, b):
        return a and b

    @staticmethod
    def or_(a, b):
        return a or b

    @staticmethod
    def not_(a):
        return not a

    @staticmethod
    def all(a):
        return bool(a)


def _np_clip(x, lo, hi):
    return np.where(x < lo, lo, np.where(x > hi, hi, x))


def _np_clamp(x, lo, hi):
    return np.minimum(np.maximum(x, lo), hi)


class _Array:
    """numpy arrays, one element per case."""

    array = True
    where = staticmethod(np.where)
    minimum = staticmethod(np.minimum)
    maximum = staticmethod(np.maximum)
    clip = staticmethod(_np_clip)
    clamp = staticmethod(_np_clamp)
    abs = staticmethod(np.abs)
    exp = staticmethod(np.exp)
    copysign = staticmethod(np.copysign)
    isfinite = staticmethod(np.isfinite)
    and_ = staticmethod(np.logical_and)
    or_ = staticmethod(np.logical_or)
    not_ = staticmethod(np.logical_not)

    @staticmethod
    def sqrt(x):
        # The scalar path only takes the root of a non-negative number (it is chosen by a
        # branch); where() computes both sides, so the other elements must not warn.
        return np.sqrt(np.maximum(x, 0.0))

    @staticmethod
    def all_finite(*xs):
        # One sum per input (a NaN or an infinity propagates into it); only a sum that
        # overflows from finite values needs the element-wise check.
        s = 0.0
        for x in xs:
            s += x.sum() if isinstance(x, np.ndarray) else x
        if math.isfinite(s):
            return True
        return all(bool(np.all(np.isfinite(x))) for x in xs)

    @staticmethod
    def asfloat(x):
        return np.array(x, dtype=float)   # a copy: state never aliases an input

    @staticmethod
    def zeros_like(x):
        return np.zeros(np.shape(x))

    @staticmethod
    def all(a):
        return bool(np.all(a))


SCALAR = _Scalar()
ARRAY = _Array()


def ops_for(batch):
    """SCALAR for ``batch`` None, ARRAY otherwise."""
    return SCALAR if batch is None else ARRAY
