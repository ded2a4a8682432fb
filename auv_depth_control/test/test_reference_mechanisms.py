"""Mechanism tests of the reference model (auv_depth_control.reference), on known answers.

Families: small-signal recurrence (the documented cascade, exactly), braking (with a fast rate
loop the rate equals the braking demand sqrt(2 a_b (|e| - lin / 2)), a_b = 0.8 a_max), rate
limit (the demand is clipped: the rate approaches v_max exponentially, not at a_max), reported
acceleration (the change of rate over dt, limits included), final value, defaults and checks.
"""

import math

import numpy as np
import pytest

from auv_depth_control.exceptions import ConfigError
from auv_depth_control.reference import ReferenceConfig, ReferenceModel, ReferenceState

DT = 0.02


def _states(m, target, n, rate=0.0, speed=None, dt=DT):
    out = [m.state]
    for _ in range(n):
        out.append(m.step(target, dt, rate, speed))
    return out


def test_small_signal_follows_the_cascade_exactly():
    """Far from every limit the update is v' = v + dt 2w (w/2 e - v), z' = z + dt (v + v')/2,
    e = target - z (the braking region starts at |e| = lin = 0.8 a_max / (w/2)^2 = 320 m)."""
    w = 0.5
    m = ReferenceModel(ReferenceConfig(enabled=True, bandwidth=w, max_rate=10.0,
                                       max_accel=10.0))
    m.reset(2.0)
    z, v = 2.0, 0.0
    for s in _states(m, 2.5, 1500)[1:]:
        e = 2.5 - z
        v_new = v + DT * 2 * w * (0.5 * w * e - v)
        a = (v_new - v) / DT
        z, v = z + 0.5 * (v + v_new) * DT, v_new
        assert s.depth == pytest.approx(z, abs=1e-12)
        assert s.rate == pytest.approx(v, abs=1e-12)
        assert s.accel == pytest.approx(a, abs=1e-9)
    assert abs(z - 2.5) < 1e-3


def test_fast_rate_loop_rides_the_braking_curve():
    """bandwidth 60 rad/s (2 w dt > 1: the rate reaches its demand within a step): once the
    rate no longer grows at a_max and while it is below v_max, it equals the braking demand
    sqrt(2 a_b (|e| - lin / 2)) of the error before the step, a_b = 0.8 a_max; the reference
    stops at the target (w dt = 1.2 is far beyond any sane tuning: the discrete linear region
    then overshoots by 0.1 mm; no overshoot at w dt << 1 is tested in test_reference.py)."""
    w, amax, vmax = 60.0, 0.2, 0.5
    m = ReferenceModel(ReferenceConfig(enabled=True, bandwidth=w, max_rate=vmax,
                                       max_accel=amax))
    m.reset(0.0)
    states = _states(m, 20.0, int(50 / DT))
    ab = 0.8 * amax
    lin = ab / (0.5 * w) ** 2
    checked = 0
    for prev, s in zip(states, states[1:]):
        if prev is None:
            continue
        e = 20.0 - prev.depth
        braking = math.sqrt(2 * ab * (e - 0.5 * lin)) if e > lin else 0.5 * w * e
        if s.rate < vmax - 1e-9 and abs(s.accel) < amax - 1e-9 and s.accel < 0.0:
            assert s.rate == pytest.approx(braking, rel=1e-9, abs=1e-12)
            checked += 1
    assert checked > 100
    assert max(s.depth for s in states[1:]) <= 20.0 + 1e-3
    assert states[-1].depth == pytest.approx(20.0, abs=1e-6)
    # the linear region near the target: demand w/2 e
    m2 = ReferenceModel(ReferenceConfig(enabled=True, bandwidth=w, max_rate=vmax,
                                        max_accel=amax))
    m2.reset(0.0)
    s = m2.step(0.5 * lin, DT)
    assert s.rate == pytest.approx(min(0.5 * w * 0.5 * lin, amax * DT), rel=1e-12)


def test_rate_demand_is_clipped_at_the_rate_limit():
    """A far target with a generous acceleration limit: the rate approaches v_max as
    v' = v + dt 2w (v_max - v) (the demand is v_max, not the unclipped w/2 e), and the reported
    acceleration is the actual change of rate, the final clip included."""
    w, vmax = 0.5, 0.3
    m = ReferenceModel(ReferenceConfig(enabled=True, bandwidth=w, max_rate=vmax,
                                       max_accel=50.0))
    m.reset(0.0)
    v = 0.0
    for s in _states(m, 1000.0, 500)[1:]:
        v = v + DT * 2 * w * (vmax - v)
        assert s.rate == pytest.approx(v, abs=1e-12)
    for sign in (1.0, -1.0):
        fast = ReferenceModel(ReferenceConfig(enabled=True, bandwidth=200.0, max_rate=vmax,
                                              max_accel=50.0))
        fast.reset(0.0)
        states = _states(fast, sign * 1000.0, 20)
        prev_rate = 0.0
        for s in states[1:]:
            assert abs(s.rate) <= vmax
            assert s.accel == pytest.approx((s.rate - prev_rate) / DT, abs=1e-9)
            prev_rate = s.rate
        assert states[-1].rate == sign * vmax


def test_target_rate_is_followed_and_its_change_is_the_acceleration_feedforward():
    """Started on a target moving at 0.2 m/s: the reference moves with it (zero error); a ramp
    in the target rate appears as the reference's acceleration."""
    cfg = ReferenceConfig(enabled=True, bandwidth=0.5, max_rate=1.0, max_accel=1.0)
    m = ReferenceModel(cfg)
    m.reset(0.0, rate=0.2)
    for k in range(200):   # the target at the start of the step, the state at its end
        s = m.step(0.2 * k * DT, DT, 0.2)
        assert s.depth == pytest.approx(0.2 * (k + 1) * DT, abs=1e-12)
        assert s.rate == pytest.approx(0.2, abs=1e-12)
    z = s.depth
    r = 0.2
    for k in range(200):   # the target's rate grows at 0.05 m/s^2
        r += 0.05 * DT
        z += r * DT
        s = m.step(z, DT, r)
    assert s.accel == pytest.approx(0.05, abs=2e-3)
    assert s.rate == pytest.approx(r, abs=5e-3)


def test_target_rate_is_limited_to_the_rate_limit():
    m = ReferenceModel(ReferenceConfig(enabled=True, max_rate=0.4, max_accel=10.0))
    m.reset(0.0, rate=0.4)
    for k in range(100):
        s = m.step(5.0 * (k + 1) * DT, DT, 5.0)
        assert s.rate <= 0.4
    assert s.rate == 0.4


def test_state_before_and_after_the_first_step():
    m = ReferenceModel(ReferenceConfig(enabled=True))
    assert m.state is None and not m.started
    m.reset(3.0)
    assert m.started and m.state == ReferenceState(3.0, 0.0, 0.0)
    m.step(3.0, DT)
    assert m.state == ReferenceState(3.0, 0.0, 0.0)
    with pytest.raises(AttributeError):
        m.state.depth = 1.0   # frozen


def test_defaults_and_rate_limit_at_the_default_pitch_limit():
    c = ReferenceConfig()
    assert (c.enabled, c.bandwidth, c.max_rate, c.max_accel, c.speed_margin) == \
        (False, 0.5, 1.0, 0.1, 0.0)
    m = ReferenceModel(c)
    assert m.pitch_limit == 0.35
    s = ReferenceConfig(speed_margin=0.5)
    assert s.rate_limit(2.0) == pytest.approx(0.5 * 2.0 * math.sin(0.35), rel=1e-15)
    assert s.rate_limit(-2.0) == s.rate_limit(2.0)
    assert s.rate_limit(100.0) == 1.0
    assert s.rate_limit(None) == 1.0
    assert ReferenceConfig(speed_margin=0.0).rate_limit(0.1) == 1.0


@pytest.mark.parametrize('pitch_limit', [0.0, -0.1, math.pi / 2, math.nan, math.inf])
def test_pitch_limit_outside_the_open_quarter_turn_is_refused(pitch_limit):
    with pytest.raises(ConfigError, match='^pitch_limit:'):
        ReferenceModel(ReferenceConfig(), pitch_limit)


@pytest.mark.parametrize('field,value', [('bandwidth', -1.0), ('max_rate', 0.0),
                                         ('max_accel', -0.1), ('speed_margin', -0.1),
                                         ('bandwidth', math.inf), ('speed_margin', math.nan)])
def test_more_bad_configurations_are_refused(field, value):
    with pytest.raises(ConfigError, match=f'^reference.{field}:'):
        ReferenceConfig(**{field: value})


def test_edges_of_the_valid_configuration_are_accepted():
    ReferenceConfig(speed_margin=1.0)
    ReferenceConfig(speed_margin=0.0)
    ReferenceConfig(bandwidth=1e-9, max_rate=1e-9, max_accel=1e-9)


@pytest.mark.parametrize('sign', [1.0, -1.0])
def test_cruise_at_the_rate_limit_ignores_a_slowing_target_rate(sign):
    """Cruising at v_max toward a far target: the demand is v_max whatever the target's own
    rate, so a target rate that slows (its change is an acceleration feed-forward toward
    zero) leaves the rate at exactly v_max, not one step below it."""
    m = ReferenceModel(ReferenceConfig(enabled=True, bandwidth=0.5, max_rate=0.4,
                                       max_accel=0.2))
    m.reset(0.0, rate=sign * 0.4)
    for k in range(50):
        s = m.step(sign * 1000.0, DT, sign * 0.1)
        assert s.rate == sign * 0.4
    for k in range(50):
        s = m.step(sign * 1000.0, DT, sign * (0.1 - 0.001 * (k + 1)))
        assert s.rate == sign * 0.4 and s.accel == 0.0


def test_reported_acceleration_is_the_change_of_rate_on_random_inputs():
    """Jumpy target rates near a small rate limit (the rate limit clips v + a dt): on every
    step |rate| <= v_max, |accel| <= a_max and accel = (rate - previous rate) / dt."""
    rng = np.random.default_rng(5)
    m = ReferenceModel(ReferenceConfig(enabled=True, bandwidth=0.5, max_rate=0.4,
                                       max_accel=0.2))
    m.reset(0.0, rate=0.4)
    prev, clipped = 0.4, 0
    for k in range(3000):
        target = 3.0 * math.sin(0.01 * k) + rng.normal(0.0, 0.5)
        s = m.step(target, DT, rng.uniform(-0.6, 0.6))
        assert abs(s.rate) <= 0.4 and abs(s.accel) <= 0.2 + 1e-12
        assert s.accel == pytest.approx((s.rate - prev) / DT, abs=1e-9)
        clipped += abs(s.rate) == 0.4
        prev = s.rate
    assert clipped >= 5


def test_speed_margin_above_one_is_refused():
    with pytest.raises(ConfigError, match='^reference.speed_margin:'):
        ReferenceConfig(speed_margin=1.001)


def test_acceleration_is_recomputed_when_the_rate_limit_clips():
    """Just below v_max, braking demand 0.35 m/s, then the target's rate steps up (its change
    is a large acceleration feed-forward): v + a_max dt passes v_max, the rate is clipped at
    v_max and the reported acceleration is the actual (v_max - v) / dt, not a_max."""
    m = ReferenceModel(ReferenceConfig(enabled=True, bandwidth=0.5, max_rate=0.4,
                                       max_accel=0.2))
    m.reset(0.0, rate=0.4)
    v = m.step(2.81, DT, -0.35).rate
    assert v < 0.4
    s = m.step(2.81, DT, -0.32)
    assert s.rate == 0.4
    assert s.accel == pytest.approx((0.4 - v) / DT, rel=1e-9)
    assert s.accel < 0.1
