"""Tests of the reference model (auv_depth_control.reference).

Families: limits (rate and acceleration within their limits on every step, a step at the first
sample included), shape (no overshoot on steps of any size, critically damped small-signal
response against the closed form), tracking (a sinusoid given with its rate is followed with a
small lag), speed (the rate limit follows U sin(pitch_limit)), input checks.
"""

import math

import numpy as np
from numpy.testing import assert_allclose
import pytest

from auv_depth_control.exceptions import ConfigError
from auv_depth_control.reference import ReferenceConfig, ReferenceModel

DT = 0.02


def run(model, target, n, rate=None, speed=None):
    out = []
    for k in range(n):
        t = k * DT
        r = target(t) if callable(target) else target
        v = rate(t) if callable(rate) else 0.0
        s = model.step(r, DT, v, speed)
        out.append((s.depth, s.rate, s.accel))
    return np.array(out)


# --- limits ----------------------------------------------------------------------------------

@pytest.mark.parametrize('size', [0.1, 1.0, 10.0, 50.0, -10.0])
def test_step_at_t0_respects_the_limits_and_does_not_overshoot(size):
    """From rest at 0 with the target already at ``size`` on the first sample: |rate| <=
    max_rate and |accel| <= max_accel on every step (1e-12 for float rounding), the reference
    never passes the target (1e-9 m) and ends there (1 mm after 200 s)."""
    cfg = ReferenceConfig(enabled=True, bandwidth=1.0, max_rate=0.65, max_accel=0.2)
    m = ReferenceModel(cfg)
    m.reset(0.0)
    s = run(m, size, int(200 / DT))
    assert np.max(np.abs(s[:, 1])) <= 0.65 + 1e-12
    assert np.max(np.abs(s[:, 2])) <= 0.2 + 1e-12
    assert np.max(np.sign(size) * (s[:, 0] - size)) <= 1e-9
    assert abs(s[-1, 0] - size) < 1e-3
    # The first step moves by at most max_accel dt^2 / 2 (it starts at rest).
    assert abs(s[0, 0]) <= 0.5 * 0.2 * DT * DT + 1e-15


def test_unstarted_model_starts_at_the_first_target():
    """Without a reset depth the model starts at the first target, at rest."""
    m = ReferenceModel(ReferenceConfig(enabled=True))
    s = m.step(7.0, DT)
    assert (s.depth, s.rate, s.accel) == (7.0, 0.0, 0.0)


# --- shape -----------------------------------------------------------------------------------

def test_small_step_is_critically_damped():
    """A step small enough to stay linear (|e| below the braking distance, rates far from the
    limits) follows z = 1 - (1 + w t) e^{-w t}; the discrete update is a first-order scheme, so
    the tolerance is a few w dt (2 % of the step)."""
    w = 0.5
    m = ReferenceModel(ReferenceConfig(enabled=True, bandwidth=w, max_rate=10.0,
                                       max_accel=10.0))
    m.reset(0.0)
    s = run(m, 0.01, int(30 / DT))
    t = (np.arange(len(s)) + 1) * DT
    assert_allclose(s[:, 0], 0.01 * (1 - (1 + w * t) * np.exp(-w * t)), atol=2e-4)


# --- tracking --------------------------------------------------------------------------------

def test_sinusoid_with_its_rate_is_tracked():
    """10 + 5 sin(2 pi t / 60) given with its rate: after the start-up transient (60 s) the
    reference is within 5 mm of the target (rate and acceleration feed-forward; the
    acceleration is a backward difference of the rate, half a step late: about 2 mm)."""
    w0 = 2 * math.pi / 60
    m = ReferenceModel(ReferenceConfig(enabled=True, bandwidth=1.0, max_rate=0.65,
                                       max_accel=0.2))
    m.reset(10.0)
    s = run(m, lambda t: 10 + 5 * math.sin(w0 * t), int(180 / DT),
            rate=lambda t: 5 * w0 * math.cos(w0 * t))
    t = (np.arange(len(s)) + 1) * DT
    ref = 10 + 5 * np.sin(w0 * t)   # the state after a step is the reference one dt later
    assert np.max(np.abs(s[t > 60, 0] - ref[t > 60])) < 0.005


# --- speed -----------------------------------------------------------------------------------

def test_rate_limit_follows_the_speed():
    """speed_margin 0.8, pitch_limit 0.25: at U = 2 m/s the limit is 0.8 * 2 sin(0.25), below
    max_rate; without a speed it is max_rate."""
    cfg = ReferenceConfig(enabled=True, max_rate=1.0, max_accel=0.2, speed_margin=0.8)
    m = ReferenceModel(cfg, pitch_limit=0.25)
    m.reset(0.0)
    s = run(m, 50.0, int(60 / DT), speed=2.0)
    assert_allclose(np.max(s[:, 1]), 0.8 * 2 * math.sin(0.25), rtol=1e-12)
    assert cfg.rate_limit(None, 0.25) == 1.0


def test_speed_drop_brings_the_rate_down_within_the_acceleration_limit():
    """Cruising at 0.6 m/s when U halves: the rate comes down to the new limit at max_accel."""
    cfg = ReferenceConfig(enabled=True, max_rate=1.0, max_accel=0.2, speed_margin=1.0)
    m = ReferenceModel(cfg, pitch_limit=0.2)
    m.reset(0.0)
    run(m, 100.0, int(30 / DT), speed=3.0)
    s = run(m, 100.0, int(10 / DT), speed=1.5)
    assert np.max(np.abs(s[:, 2])) <= 0.2 + 1e-12
    assert_allclose(s[-1, 1], 1.5 * math.sin(0.2), rtol=1e-12)


# --- input checks ----------------------------------------------------------------------------

def test_non_finite_input_is_refused_and_changes_nothing():
    m = ReferenceModel(ReferenceConfig(enabled=True))
    m.reset(1.0)
    m.step(5.0, DT)
    before = m.state
    for bad in (dict(target=math.nan), dict(target_rate=math.inf), dict(dt=math.nan),
                dict(speed=math.nan), dict(dt=0.0)):
        args = dict(target=5.0, dt=DT, target_rate=0.0, speed=None)
        args.update(bad)
        with pytest.raises(ValueError):
            m.step(**args)
        assert m.state == before


@pytest.mark.parametrize('field,value', [('bandwidth', 0.0), ('max_rate', -1.0),
                                         ('max_accel', math.nan), ('speed_margin', 1.5)])
def test_bad_configuration_is_refused(field, value):
    with pytest.raises(ConfigError, match=f'reference.{field}'):
        ReferenceConfig(**{field: value})
