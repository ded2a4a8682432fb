"""The controller's safety layer (``Autopilot``: input checks, time rules, watchdog,
failsafes, rate limit through reconfiguration), tested directly (pure core, no ROS).

Families, each proving one rule:
- time rules: an old stamp is refused unless the node's own clock went back; a stamp ahead of
  the clock never locks out the good samples after it; ``state.max_age`` is on by default;
  ``0 = off`` of ``state.max_age`` / ``state.max_future`` is honoured.
- rate limit through reconfiguration: a change that would make the command jump (a
  delta_limit far below the command in force) is refused with its reason and changes nothing;
  for random sequences of changes, no command exceeds the limit in force nor moves faster than
  its rate limit.
- unsafe values: every value that inverts or disables the loop is refused, naming the
  parameter (sign of each gain, watchdog upper bound, smallest rate limit, depth ranges).
"""


import math

import numpy as np
import pytest

from auv_depth_control.autopilot import Autopilot, ERROR, OK, WARN
from auv_depth_control.exceptions import ConfigError
from auv_depth_control.parameters.controller import controller_from_params, NODE_PARAMS
from auv_depth_control.parameters.schema import check_value, defaults

DT = 0.02


def make(**over):
    p = defaults(NODE_PARAMS)
    p.update({k.replace('__', '.'): v for k, v in over.items()})
    cfg, settings = controller_from_params(p)
    return Autopilot(cfg, settings, DT)


def feed(ap, t, depth=5.0, clock=None, age=None, arrival=None, **kw):
    """A state stamped ``t`` arriving when the node's clock reads ``clock`` (default: t)."""
    clock = t if clock is None else clock
    return ap.on_state(t, depth, 0.0, 0.0, 0.0, arrival=clock if arrival is None else arrival,
                       age=clock - t if age is None else age, clock=clock, **kw)


# -- time rules --------------------------------------------------------------------------------
def test_max_age_is_on_by_default():
    ap = make()
    assert ap.settings.state_max_age == 0.5
    assert feed(ap, 10.0) == ''
    assert 'old on arrival' in feed(ap, 10.3, clock=10.85)    # 0.55 s old
    assert feed(ap, 10.9, clock=10.95) == ''


@pytest.mark.parametrize('old', [0.0, 3.7, 98.6])   # seconds old, on a clock that runs on
def test_an_old_stamp_is_refused_while_the_clock_did_not_go_back(old):
    ap = make(state__max_age=0.0)      # even with the age check off
    t = 100.0
    assert feed(ap, t) == ''
    used = 0
    for k in range(1, 101):           # good and old samples alternate
        now = t + k * DT
        assert feed(ap, now, depth=6.0) == ''
        r = feed(ap, now - old - 1e-3, depth=40.0, clock=now)
        used += r == ''
        assert ap.state.depth == 6.0
    assert used == 0 and ap.time_jumps == 0
    assert 'not newer' in feed(ap, t, depth=40.0, clock=t + 2.1 + 1.0)


def test_time_goes_back_only_when_the_nodes_clock_does():
    ap = make()
    assert feed(ap, 50.0) == ''
    ap.on_setpoint(5.0, None, arrival=50.0)
    ap.step(50.0)
    # the simulation restarted: its stamps and the node's /clock both at 0.3 s
    assert feed(ap, 0.3, clock=0.3) == ''
    assert ap.time_jumps == 1 and ap.state.stamp == 0.3
    assert feed(ap, 0.32, clock=0.32) == ''
    # a clock back by less than state.time_jump (1 s) is not a new time base
    assert 'not newer' in feed(ap, 0.1, clock=0.32 - 0.9, age=0.0)
    assert ap.time_jumps == 1


def test_no_clock_means_no_time_jump():
    ap = make()
    assert ap.on_state(50.0, 5.0, 0.0, 0.0, 0.0, arrival=50.0) == ''
    assert 'not newer' in ap.on_state(0.0, 5.0, 0.0, 0.0, 0.0, arrival=50.1)
    assert ap.time_jumps == 0


def test_time_jump_zero_means_never():
    ap = make(state__time_jump=0.0)
    assert feed(ap, 50.0) == ''
    assert 'not newer' in feed(ap, 0.3, clock=0.3)
    assert ap.time_jumps == 0


@pytest.mark.parametrize('ahead', [0.31, 0.49])
def test_a_stamp_near_the_future_limit_does_not_lock_out_good_ones(ahead):
    ap = make()                        # state.max_future 0.5 s
    refused_good = used_future = 0
    for k in range(200):               # 4 s: good samples at 50 Hz, a future one every 0.3 s
        now = 20.0 + k * DT
        if k % 15 == 0:
            used_future += feed(ap, now + ahead, depth=9.0, clock=now) == ''
        refused_good += feed(ap, now - 0.003, depth=5.0, clock=now) != ''
    assert refused_good == 0
    assert used_future == 14           # within the limit: used, but never more than that


def test_a_stamp_beyond_the_future_limit_is_refused_with_its_reason():
    ap = make(state__max_future=0.25)
    assert feed(ap, 1.0) == ''
    r = feed(ap, 1.3, clock=1.02)
    assert r.startswith('stamp 0.280 s in the future') and '0.25 s' in r
    assert feed(ap, 1.04) == ''


def test_max_future_zero_is_off():
    ap = make(state__max_future=0.0)
    assert feed(ap, 1.0) == ''
    assert feed(ap, 3601.0, clock=1.02) == ''      # far ahead: accepted (check off) ...
    assert feed(ap, 1.04) == ''                    # ... and locks nothing out
    assert ap.time_jumps == 0


def test_max_age_zero_is_off():
    ap = make(state__max_age=0.0)
    assert feed(ap, 1.0, clock=1000.0) == ''


def test_duplicate_stamp_refused_even_ahead_of_the_clock():
    ap = make()
    assert feed(ap, 1.2, clock=1.0) == ''          # ahead: the order cap is the clock, 1.0
    assert 'not newer' in feed(ap, 1.2, clock=1.01)
    assert feed(ap, 1.21, clock=1.02) == ''


# -- rate limit through reconfiguration ----------------------------------------------------------
def build(**over):
    p = defaults(NODE_PARAMS)
    p.update({k.replace('__', '.'): v for k, v in over.items()})
    return controller_from_params(p)


def saturate(ap, steps=400, depth=0.0, target=60.0):
    """Drive the command to its limit (a target far below the vehicle)."""
    for k in range(steps):
        t = 1.0 + k * DT
        feed(ap, t, depth=depth)
        ap.on_setpoint(target, None, arrival=t)
        ap.step(t)
    return t


def test_lowering_delta_limit_below_the_command_is_refused_and_changes_nothing():
    ap = make(delta_limit=0.35, delta_rate_limit=0.02, mode='pid')
    t = saturate(ap, steps=1100)      # 0.35 rad at 0.02 rad/s: 17.5 s
    held = ap.ctrl.last.delta_s
    assert abs(held) == pytest.approx(0.35)
    cfg, settings = build(delta_limit=0.03, delta_rate_limit=0.02, mode='pid')
    with pytest.raises(ConfigError, match=r'^delta_limit: 0.03 rad is below the command in '
                       r'force \((-)?0.3500 rad\) by more than the rate limit moves it in one '
                       r'period \(0.0004 rad\)'):
        ap.reconfigure(cfg, settings)
    assert ap.ctrl.config.delta_limit == 0.35      # nothing changed
    r = ap.step(t + DT)
    assert abs(r.delta_s) <= 0.35 and abs(r.delta_s - held) <= 0.02 * DT + 1e-12


def test_lowering_delta_limit_within_one_period_of_the_rate_limit_is_taken():
    ap = make(delta_limit=0.2, delta_rate_limit=0.5, mode='pid')
    t = saturate(ap)
    held = ap.ctrl.last.delta_s                    # +-0.2
    ap.reconfigure(*build(delta_limit=0.2 - 0.5 * DT, delta_rate_limit=0.5, mode='pid'))
    r = ap.step(t + DT)
    assert abs(r.delta_s) <= 0.19 + 1e-12 and abs(r.delta_s - held) <= 0.5 * DT + 1e-12


def test_without_a_rate_limit_the_new_limit_applies_at_once():
    ap = make(delta_limit=0.3, delta_rate_limit=0.0, mode='pid')
    t = saturate(ap)
    ap.reconfigure(*build(delta_limit=0.05, delta_rate_limit=0.0, mode='pid'))
    assert abs(ap.step(t + DT).delta_s) == pytest.approx(0.05)


def test_random_parameter_changes_never_break_the_limits():
    rng = np.random.default_rng(20261217)
    ap = make(delta_limit=0.4, delta_rate_limit=0.3, mode='pid')
    limit, rate = 0.4, 0.3
    prev, refused, taken, t = 0.0, 0, 0, 1.0
    for k in range(3000):
        t += DT
        if k % 40 == 0:
            over = dict(delta_limit=float(rng.uniform(0.01, 0.5)),
                        delta_rate_limit=float(rng.choice([0.0, 0.01, rng.uniform(0.01, 1.0)])),
                        mode=str(rng.choice(['pid', 'fuzzy', 'fuzzy_lead'])))
            try:
                ap.reconfigure(*build(**over))
                limit, rate = over['delta_limit'], over['delta_rate_limit']
                taken += 1
            except ConfigError as e:
                assert str(e).startswith('delta_limit: ')
                refused += 1
        feed(ap, t, depth=float(5.0 + 4.0 * np.sin(0.05 * k)))
        ap.on_setpoint(float(rng.choice([0.0, 10.0, 50.0])), None, arrival=t)
        d = ap.step(t).delta_s
        assert abs(d) <= limit + 1e-12, (k, d, limit)
        if rate > 0.0:
            assert abs(d - prev) <= rate * DT + 1e-12, (k, d, prev, rate)
        prev = d
    assert refused > 3 and taken > 30      # both paths exercised


# -- unsafe values are refused -----------------------------------------------------------------
_SPECS = {s.name: s for s in NODE_PARAMS}


def validate(name, value):
    """What a parameter file or a runtime change goes through: the spec, then the whole set."""
    p = defaults(NODE_PARAMS)
    p[name] = check_value(_SPECS[name], value)
    return controller_from_params(p)


@pytest.mark.parametrize('name,value,why', [
    ('fuzzy.u_gain', -0.7, 'below the minimum'),
    ('fuzzy.u_gain', 0.0, 'below the minimum'),
    ('lead.gain', -2.5, 'below the minimum'),
    ('outer_pid.kp', -0.01, 'below the minimum'),
    ('inner_pid.kd', -1.0, 'below the minimum'),
    ('inner_pid.ki', 2e4, 'above the maximum'),
    ('fuzzy.e_gain', 0.0, 'below the minimum'),
    ('watchdog.timeout', 37.0, 'above the maximum'),
    ('watchdog.timeout', 0.0, 'below the minimum'),
    ('delta_rate_limit', 1e-300, 'freezes the command'),
    ('delta_rate_limit', 0.0099, 'freezes the command'),
    ('delta_rate_limit', 25.0, 'above the maximum'),
    ('state.max_depth', -3.0, 'below the minimum'),
    ('state.max_depth', 0.0, 'below the minimum'),
    ('state.min_depth', 2.0, 'above the maximum'),
    ('setpoint.min_depth', -0.25, 'below the minimum'),
    ('setpoint.max_depth', 0.0, 'below the minimum'),
    ('failsafe.max_depth', 0.0, 'below the minimum'),
    ('failsafe.max_depth', 1500.0, 'beyond state.max_depth'),
    ('fuzzy.default_output', 7.0, 'outside the u universe'),
    ('state.max_age', 1e6, 'above the maximum'),
    ('state.max_future', 1e6, 'above the maximum'),
])
def test_unsafe_values_are_refused_naming_the_parameter(name, value, why):
    with pytest.raises(ConfigError, match=rf'^{name}: .*{why}'):
        validate(name, value)


@pytest.mark.parametrize('name,value', [
    ('delta_rate_limit', 0.0), ('delta_rate_limit', 0.01), ('watchdog.timeout', 10.0),
    ('setpoint.min_depth', 0.0), ('state.min_depth', 0.0), ('fuzzy.u_gain', 1e-6),
    ('lead.gain', 1.2), ('state.max_age', 0.0), ('state.max_future', 0.0),
])
def test_the_boundaries_themselves_are_legal(name, value):
    cfg, settings = validate(name, value)
    assert cfg is not None and settings is not None


# -- a filter left non-finite is reset, never kept ---------------------------------------------
def test_a_non_finite_observer_state_is_reset_and_the_command_held():
    ap = make(mode='pid', delta_rate_limit=0.3)
    t = 1.0
    for k in range(50):
        t = 1.0 + k * DT
        feed(ap, t, depth=5.0 + 0.01 * k)
        ap.on_setpoint(6.0, None, arrival=t)
        ap.step(t)
    held = ap.ctrl.last.delta_s
    ap.ctrl._observer._x = [math.nan, 0.0, 0.0]      # a poisoned filter state
    t += DT
    feed(ap, t, depth=5.5)
    r = ap.step(t)
    assert ap.filter_resets == 1
    assert r.status == WARN and r.failsafe == 'non-finite filter state: loops reset'
    assert math.isfinite(r.delta_s) and abs(r.delta_s - held) <= 0.3 * DT + 1e-12
    for k in range(1, 20):                             # and it does not stick
        feed(ap, t + k * DT, depth=5.5)
        r = ap.step(t + k * DT)
        assert r.status != ERROR and r.failsafe == '' and math.isfinite(r.loop.depth_estimate)
    assert ap.filter_resets == 1


# -- inputs: what is accepted, with what reason ------------------------------------------------
def test_a_fresh_autopilot_has_no_state_no_setpoint_no_reason():
    ap = make()
    assert (ap.state, ap.setpoint, ap.has_state, ap.has_setpoint, ap.last_reason) == (
        None, None, False, False, '')
    assert (ap.rejected_state, ap.rejected_setpoint, ap.clamped_setpoint, ap.stale_events,
            ap.time_jumps, ap.filter_resets) == (0, 0, 0, 0, 0, 0)
    assert ap.state_age(3.0) == math.inf
    assert ap.stale_reason(3.0) == 'no state received'
    r = ap.step(3.0)
    assert r.status == ERROR and r.failsafe == 'no state received' and ap.stale_events == 0


@pytest.mark.parametrize('field', range(5))
@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
def test_a_non_finite_field_is_refused(field, bad):
    ap = make()
    vals = [1.0, 5.0, 0.0, 0.0, 0.0]
    vals[field] = bad
    assert ap.on_state(*vals, arrival=1.0, clock=1.0) == 'non-finite state'
    assert ap.rejected_state == 1 and ap.state is None


@pytest.mark.parametrize('speed,ok', [(0.0, True), (2.5, True), (-1e-9, False),
                                      (math.nan, False), (math.inf, False)])
def test_the_forward_speed_must_be_finite_and_not_negative(speed, ok):
    ap = make()
    r = feed(ap, 1.0, speed=speed)
    assert (r == '') == ok, r
    if ok:
        assert ap.state.speed == speed
    else:
        assert r.startswith('forward speed') and 'not finite and >= 0' in r


@pytest.mark.parametrize('depth,pitch,why', [
    (-5.01, 0.0, 'depth -5.010 m outside [-5.0, 1000.0]'),
    (1000.01, 0.0, 'depth 1000.010 m outside [-5.0, 1000.0]'),
    (5.0, 1.51, 'pitch 1.510 rad beyond 1.5'), (5.0, -1.51, 'pitch -1.510 rad beyond 1.5'),
])
def test_out_of_range_states_are_refused_with_the_reason(depth, pitch, why):
    ap = make()
    assert ap.on_state(1.0, depth, 0.0, pitch, 0.0, arrival=1.0, clock=1.0) == why


@pytest.mark.parametrize('depth,pitch', [(-5.0, 0.0), (1000.0, 1.5), (0.0, -1.5)])
def test_the_range_limits_themselves_are_accepted(depth, pitch):
    ap = make()
    assert ap.on_state(1.0, depth, 0.0, pitch, 0.0, arrival=1.0, clock=1.0) == ''
    assert ap.state == (1.0, depth, 0.0, pitch, 0.0, None)


# -- setpoints ----------------------------------------------------------------------------------
def test_setpoints_accepted_clamped_and_refused():
    ap = make(setpoint__min_depth=0.5, setpoint__max_depth=40.0)
    assert ap.on_setpoint(12.0, 0.3, arrival=1.0) == ''
    assert ap.setpoint == (12.0, 0.3, False) and ap.has_setpoint
    assert ap.on_setpoint(40.0, None, arrival=1.1) == ''          # the limits are inside
    assert ap.setpoint == (40.0, 0.0, False)
    assert ap.on_setpoint(0.5, -0.2, arrival=1.2) == ''
    assert ap.setpoint == (0.5, -0.2, False) and ap.clamped_setpoint == 0
    assert ap.on_setpoint(55.0, 0.4, arrival=1.3) == ''           # clamped, rate dropped
    assert ap.setpoint == (40.0, 0.0, True)
    assert ap.on_setpoint(-3.0, None, arrival=1.4) == ''
    assert ap.setpoint == (0.5, 0.0, True) and ap.clamped_setpoint == 2
    for bad in ((math.nan, None), (math.inf, 0.0), (5.0, math.nan), (5.0, -math.inf)):
        assert ap.on_setpoint(*bad, arrival=1.5) == 'non-finite setpoint'
    assert ap.rejected_setpoint == 4 and ap.setpoint == (0.5, 0.0, True)


def test_a_clamped_setpoint_is_a_warning_and_an_exact_one_is_ok():
    ap = make(mode='pid', setpoint__max_depth=5.0)
    feed(ap, 1.0, depth=5.0)
    ap.on_setpoint(5.0, None, arrival=1.0)
    r = ap.step(1.0)
    assert r.status == OK and r.failsafe == '' and r.depth_setpoint == 5.0 and r.depth == 5.0
    ap.on_setpoint(9.0, None, arrival=1.01)
    feed(ap, 1.02, depth=5.0)
    r = ap.step(1.02)
    assert r.status == WARN and r.failsafe == '' and r.depth_setpoint == 5.0


# -- watchdog and failsafe --------------------------------------------------------------------
def test_watchdog_reasons_in_order_and_the_arrival_clock():
    ap = make(watchdog__timeout=0.5, setpoint__timeout=1.5)   # exact binary fractions
    assert ap.stale_reason(0.0) == 'no state received'
    feed(ap, 10.0, arrival=100.0)
    assert ap.state_age(100.25) == 0.25
    assert ap.stale_reason(100.0) == 'no setpoint received'
    ap.on_setpoint(5.0, None, arrival=100.0)
    assert ap.stale_reason(100.5) == ''                     # exactly the timeout: not stale
    assert ap.stale_reason(100.5078125) == 'state older than 0.5 s'
    ap.refresh_state_arrival(101.0)                         # lockstep: the state is current
    assert ap.state_age(101.0) == 0.0
    assert ap.stale_reason(101.5) == ''                     # setpoint 1.5 s old: exactly
    assert ap.stale_reason(101.5078125) in ('setpoint older than 1.5 s',
                                            'state older than 0.5 s')
    ap.refresh_state_arrival(101.25)
    assert ap.stale_reason(101.5078125) == 'setpoint older than 1.5 s'


def test_refresh_before_any_state_does_nothing():
    ap = make()
    ap.refresh_state_arrival(5.0)
    assert ap.state_age(5.0) == math.inf


def test_failsafe_reached_within_the_rate_limit_and_control_resumes():
    ap = make(mode='pid', delta_rate_limit=0.2, failsafe__delta_s=-0.1, watchdog__timeout=0.5)
    t = saturate(ap, steps=200)                            # command at the limit (+-0.4)
    held = ap.ctrl.last.delta_s
    assert abs(held) == pytest.approx(0.4)
    ds, now = [], t
    for k in range(1, 200):                                # no state for 4 s
        now = t + k * DT
        ap.on_setpoint(60.0, None, arrival=now)
        r = ap.step(now)
        ds.append(r.delta_s)
        if now - t <= 0.5:
            assert r.status != ERROR
        else:
            assert r.status == ERROR and r.failsafe == 'state older than 0.5 s'
            assert r.depth == 0.0 and r.depth_setpoint == 60.0
    steps = [abs(b - a) for a, b in zip([held] + ds, ds)]
    assert max(steps) <= 0.2 * DT + 1e-12
    assert ds[-1] == pytest.approx(-0.1)                   # the failsafe command, reached
    assert ap.stale_events == 1 and ap.last_reason == 'state older than 0.5 s'
    feed(ap, now + DT, depth=0.0)
    r = ap.step(now + DT)
    assert r.status != ERROR and r.failsafe == '' and ap.last_reason == ''
    assert abs(r.delta_s - ds[-1]) <= 0.2 * DT + 1e-12   # resumes from the hold
    for k in range(2, 40):
        feed(ap, now + k * DT)
        ap.step(now + k * DT)
    assert ap.stale_events == 1
    for k in range(40, 80):                               # stale again: counted again
        ap.step(now + 1.0 + k * DT)
    assert ap.stale_events == 2


def test_failsafe_without_a_rate_limit_is_the_failsafe_command_at_once():
    ap = make(mode='pid', delta_rate_limit=0.0, failsafe__delta_s=0.05, delta_limit=0.3)
    saturate(ap, steps=50)
    r = ap.step(1000.0)
    assert r.status == ERROR and r.delta_s == 0.05


def test_failsafe_before_any_data_reports_zero_depths():
    ap = make()
    r = ap.step(0.0)
    assert (r.depth, r.depth_setpoint) == (math.nan, math.nan) or (
        math.isnan(r.depth) and math.isnan(r.depth_setpoint))
    ap.on_setpoint(7.0, None, arrival=0.0)
    r = ap.step(0.1)
    assert r.failsafe == 'no state received' and r.depth_setpoint == 7.0


def test_depth_envelope_pitches_up_whatever_the_setpoint():
    ap = make(mode='pid', failsafe__max_depth=30.0, setpoint__max_depth=25.0,
              delta_rate_limit=0.0)
    for k in range(50):
        t = 1.0 + k * DT
        feed(ap, t, depth=30.5)
        ap.on_setpoint(25.0, None, arrival=t)
        r = ap.step(t)
    assert r.status == WARN
    assert r.failsafe == 'depth 30.50 m beyond the maximum operating depth 30.0'
    assert r.loop.pitch_reference == pytest.approx(0.2)    # failsafe.surfacing_pitch
    feed(ap, t + DT, depth=30.0)                           # exactly the limit: normal
    r = ap.step(t + DT)
    assert r.failsafe == ''


def test_the_levels_are_the_diagnostic_levels_and_distinct():
    # diagnostic_msgs/DiagnosticStatus: OK 0, WARN 1, ERROR 2 (the node maps them one to one)
    assert (OK, WARN, ERROR) == (0, 1, 2)


def test_a_frozen_depth_is_refused_after_the_timeout_and_clears_when_it_moves():
    ap = make(state__frozen_timeout=0.25)
    for t in (1.0, 1.125, 1.25):                       # 0.25 s unchanged: still accepted
        assert feed(ap, t, depth=5.0) == ''
    r = feed(ap, 1.2578125, depth=5.0)
    assert r == 'depth frozen at 5.0 m for more than 0.25 s'
    assert ap.rejected_state == 1 and ap.state.stamp == 1.2578125 and ap.state.depth == 5.0
    assert 'not newer' in feed(ap, 1.2578125, depth=5.0)     # the refused stamp counts
    assert feed(ap, 1.3, depth=5.01) == ''                    # moving again: accepted
    assert feed(ap, 1.4, depth=5.01) == ''                    # and the timer restarted
    assert ap.rejected_state == 2


def test_frozen_check_off_by_default():
    ap = make()
    assert ap.settings.frozen_timeout == 0.0
    for k in range(100):
        assert feed(ap, 1.0 + k * 0.1, depth=5.0) == ''


# -- behaviour a user relies on, pinned one rule at a time (issue 18: untested by mutation) ---
def run(ap, t0, n, depth=5.0, target=8.0):
    """n lockstep steps from t0: state, setpoint, step; returns the results and the last t."""
    out, t = [], t0
    for k in range(n):
        t = t0 + k * DT
        assert feed(ap, t, depth=depth + 0.01 * k) == ''
        ap.on_setpoint(target, None, arrival=t)
        out.append(ap.step(t))
    return out, t


@pytest.mark.parametrize('off', [dict(observer__enabled=False, heave_feedforward=False),
                                 dict(reference__enabled=False),
                                 dict(observer__enabled=False, reference__enabled=False,
                                      heave_feedforward=False)])
def test_a_filter_that_is_off_is_not_taken_for_a_non_finite_one(off):
    ap = make(**off)
    res, _ = run(ap, 1.0, 30)
    assert ap.filter_resets == 0
    assert all(r.failsafe == '' and r.status != ERROR for r in res)


def test_reconfigure_adopts_the_new_settings_and_the_new_loop():
    ap = make(watchdog__timeout=0.5)
    twin = make(watchdog__timeout=0.5)
    _, t = run(ap, 1.0, 20)
    run(twin, 1.0, 20)
    cfg, settings = build(watchdog__timeout=2.0, inner_pid__kp=3.0)
    ap.reconfigure(cfg, settings)
    assert ap.settings is settings and ap.ctrl.config is cfg
    assert ap.stale_reason(t + 1.0) == ''                  # the new watchdog (2 s) ...
    assert twin.stale_reason(t + 1.0) == 'state older than 0.5 s'
    a, _ = run(ap, t + DT, 5)                               # ... and the new gain act
    b, _ = run(twin, t + DT, 5)
    assert a[-1].delta_s != b[-1].delta_s


def test_a_refused_reconfigure_keeps_the_old_settings():
    ap = make(delta_limit=0.35, delta_rate_limit=0.02, watchdog__timeout=0.5)
    saturate(ap, steps=1100)
    old = ap.settings
    with pytest.raises(ConfigError, match='^delta_limit: '):
        ap.reconfigure(*build(delta_limit=0.03, delta_rate_limit=0.02,
                              watchdog__timeout=3.0))
    assert ap.settings is old and ap.settings.watchdog_timeout == 0.5


def test_the_rate_limit_tolerance_is_one_picoradian():
    # abs(command) - new limit against one period of the rate limit, + 1e-12 rad of rounding
    ap = make(delta_limit=0.2, delta_rate_limit=0.5, mode='pid')
    saturate(ap)
    held = abs(ap.ctrl.last.delta_s)
    reach = 0.5 * DT
    ap.check_reconfigure(build(delta_limit=held - reach, delta_rate_limit=0.5)[0])
    ap.check_reconfigure(build(delta_limit=held - reach - 0.9e-12, delta_rate_limit=0.5)[0])
    for extra in (1.005e-12, 1.2e-12, 1e-9):
        with pytest.raises(ConfigError, match='^delta_limit: '):
            ap.check_reconfigure(build(delta_limit=held - reach - extra,
                                       delta_rate_limit=0.5)[0])


def test_a_time_jump_restarts_the_loops_from_the_command_in_force():
    ap = make(delta_rate_limit=0.3)
    _, t = run(ap, 50.0, 60, target=9.0)
    last = ap.ctrl.last.delta_s
    fresh = make(delta_rate_limit=0.3)   # what the re-initialised loops must equal
    fresh.ctrl.hold(last)
    for k in range(10):                  # the simulation restarted at 0.2 s
        s = 0.2 + k * DT
        assert feed(ap, s, depth=6.0 + 0.02 * k) == ''
        assert feed(fresh, s, depth=6.0 + 0.02 * k) == ''
        ap.on_setpoint(9.0, None, arrival=s)
        fresh.on_setpoint(9.0, None, arrival=s)
        r, f = ap.step(s), fresh.step(s)
        assert (r.delta_s, r.status, r.failsafe) == (f.delta_s, f.status, f.failsafe)
        assert r.failsafe == ''
        if k == 0:
            assert abs(r.delta_s - last) <= 0.3 * DT + 1e-12
    assert ap.time_jumps == 1 and ap.filter_resets == 0


def test_after_a_time_jump_a_first_stamp_ahead_of_the_clock_locks_nothing_out():
    ap = make()                          # max_future 0.5 s
    run(ap, 50.0, 20)
    assert feed(ap, 0.6, clock=0.3) == ''           # restarted; its first stamp 0.3 s ahead
    assert ap.time_jumps == 1
    for k in range(1, 10):                          # the new time base's good samples
        assert feed(ap, 0.3 + k * DT, depth=5.0 + 0.01 * k) == ''


def test_a_restarted_clock_whose_first_stamp_equals_the_last_one_is_a_new_time_base():
    ap = make(state__max_future=0.0)
    assert feed(ap, 5.0) == ''
    assert feed(ap, 5.0, clock=2.0, depth=5.5) == ''  # the clock went back 3 s, same stamp
    assert ap.time_jumps == 1 and ap.state.depth == 5.5


def test_a_stamp_between_the_last_accepted_and_a_frozen_refused_one_is_reordered():
    ap = make(state__frozen_timeout=0.25)
    for t in (1.0, 1.125, 1.25):
        assert feed(ap, t, depth=5.0) == ''
    assert feed(ap, 1.375, depth=5.0).startswith('depth frozen')
    r = feed(ap, 1.3125, depth=5.25)        # newer than 1.25, older than the refused 1.375
    assert r.startswith('stamp not newer')


def test_frozen_refusals_keep_the_clock_for_the_time_jump_rule():
    ap = make(state__frozen_timeout=0.25, state__max_age=0.0)
    assert feed(ap, 1.0, depth=5.0) == ''
    assert feed(ap, 1.25, depth=5.0) == ''
    t = 1.25
    for k in range(1, 50):                   # frozen for 10 s: refused, the clock runs on
        t = 1.25 + 0.2 * k
        assert feed(ap, t, depth=5.0).startswith('depth frozen')
    # the clock goes back 1.5 s from the last refusal (not from the last accepted state):
    # a new time base, accepted
    assert feed(ap, t - 1.5, depth=5.5) == ''
    assert ap.time_jumps == 1


def test_counters_count_one_per_event():
    ap = make(setpoint__max_depth=40.0)
    assert feed(ap, 1.0) == ''
    for k in range(3):
        feed(ap, 1.0)                                      # duplicates: refused
    assert ap.rejected_state == 3
    ap.on_setpoint(50.0, None, arrival=1.0)
    ap.on_setpoint(math.nan, None, arrival=1.0)
    assert (ap.clamped_setpoint, ap.rejected_setpoint) == (1, 1)


def test_a_state_exactly_max_age_old_is_accepted():
    ap = make(state__max_age=0.25)                   # binary fractions: exact ages
    assert feed(ap, 2.0, clock=2.25) == ''            # 0.25 s old: not more than the limit
    assert feed(ap, 2.125, clock=2.3828125).startswith('state 0.258 s old')


def test_after_a_sample_ahead_a_stamp_equal_to_the_last_good_one_is_refused():
    ap = make()
    assert feed(ap, 1.0) == ''                        # the order: 1.0
    assert feed(ap, 1.25, clock=1.0625) == ''         # ahead of the clock: order stays 1.0
    assert feed(ap, 1.0, clock=1.125).startswith('stamp not newer')
    assert feed(ap, 1.03125, clock=1.125) == ''       # newer than the order: accepted


def test_a_setpoint_timeout_under_a_second_is_honoured():
    ap = make(setpoint__timeout=0.75, watchdog__timeout=5.0)
    feed(ap, 10.0, arrival=100.0)
    ap.on_setpoint(5.0, None, arrival=100.0)
    assert ap.stale_reason(100.75) == ''
    assert ap.stale_reason(100.875) == 'setpoint older than 0.75 s'


def test_disarmed_steps_go_to_the_failsafe_command_and_report_the_inputs():
    ap = make(delta_rate_limit=0.2, failsafe__delta_s=0.05)
    res, t = run(ap, 1.0, 60, target=30.0)            # a command far from the failsafe one
    held = ap.ctrl.last.delta_s
    state, sp = ap.state, ap.setpoint
    prev, ds = held, []
    for _ in range(200):
        r = ap.disarmed_step()
        assert (r.status, r.failsafe, ap.last_reason) == (OK, 'disarmed', 'disarmed')
        assert (r.depth, r.depth_setpoint) == (state.depth, sp.depth)
        assert abs(r.delta_s - prev) <= 0.2 * DT + 1e-12
        prev = r.delta_s
        ds.append(r.delta_s)
    assert ds[-1] == pytest.approx(0.05) and abs(held - 0.05) > 0.1
    fresh = make()
    r = fresh.disarmed_step()
    assert math.isnan(r.depth) and math.isnan(r.depth_setpoint) and r.delta_s == 0.0
