"""Mechanism tests of the dual-loop autopilot (auv_depth_control.dual_loop): what each mechanism
must achieve, not only that nothing jumps.

Families: switches reach the new response (after set_mode / reconfigure the pitch reference
converges to that of a controller started in the new configuration, fed the same measurements,
and the vehicle reaches the target), feed-forward (on / off, sign, division by U), internal
signals on cases with a known answer (fuzzy and lead output, pitch error, saturation and rate
flags, delta_s_unlimited), configuration checks (every positivity check names its field), speed
scheduling (given vs None vs floored).
"""

from dataclasses import replace
import math

import numpy as np
import pytest

from auv_depth_control.dual_loop import DualLoopController, MODES
from auv_depth_control.exceptions import ConfigError
from auv_depth_control.lead import LeadCompensator
from auv_depth_control.model import model_from_preset
from auv_depth_control.parameters.controller import (
    default_controller_config,
    paper_controller_config,
)
from auv_plant_sim.simulator import DepthPlanePlant

MODEL = model_from_preset('table1')
DT = 0.02
TARGET = 10.0


def _shadow_run(start_cfg, new_cfg, t_switch, t_end, switch):
    """Close the loop with ``start_cfg``; at t_switch ``switch(ctrl)`` and start a fresh
    controller in ``new_cfg`` fed the same measurements (it does not drive the plant).
    Returns the times, both pitch references and the depth after the switch."""
    ctrl = DualLoopController(start_cfg, DT)
    plant = DepthPlanePlant(MODEL, DT)
    fresh = None
    k0 = int(round(t_switch / DT))
    rows = []
    for k in range(int(round(t_end / DT))):
        if k == k0:
            switch(ctrl)
            fresh = DualLoopController(new_cfg, DT)
        m = plant.measure()
        d = ctrl.update(TARGET, m.depth, m.pitch)
        if fresh is not None:
            fresh.update(TARGET, m.depth, m.pitch)
            rows.append((k * DT - t_switch, ctrl.last.pitch_reference,
                         fresh.last.pitch_reference, plant.state[1]))
        plant.step(d)
    return np.array(rows)


PAIRS = [(a, b) for a in MODES for b in MODES if a != b]


@pytest.mark.parametrize('old,new', PAIRS)
def test_mode_switch_reaches_the_new_modes_response(old, new):
    """set_mode 6 s into a +10 m step: right after the switch the pitch reference is far from
    the new mode's (bumpless), after 5 bumpless_time it is within 2 mrad of a controller
    started in the new mode on the same measurements, and 60 s after the switch the vehicle
    is at the target (a frozen bumpless offset dives to about 30 m)."""
    cfg = paper_controller_config(mode=old)
    r = _shadow_run(cfg, paper_controller_config(mode=new), 6.0, 66.0,
                    lambda c: c.set_mode(new))
    t, mine, theirs, z = r.T
    late = t >= 5 * cfg.bumpless_time
    assert np.max(np.abs(mine[late] - theirs[late])) < 2e-3
    assert abs(z[-1] - TARGET) < 0.1


NEW = {'inner_pid.kp': 15.0, 'inner_pid.ki': 4.0, 'inner_pid.kd': 3.0,
       'lead.gain': 1.5, 'lead.alpha': 0.2, 'fuzzy.u_gain': 2.0, 'outer_pid.kp': 0.3}


@pytest.mark.parametrize('mode', MODES)
def test_reconfigure_reaches_the_new_gains_response(mode):
    """reconfigure 6 s into a step: the pitch reference converges to that of a controller
    started with the new gains (lead included) and the vehicle reaches the target."""
    cfg = paper_controller_config(mode=mode)
    new = paper_controller_config(mode=mode, **NEW)
    r = _shadow_run(cfg, new, 6.0, 66.0, lambda c: c.reconfigure(new))
    t, mine, theirs, z = r.T
    late = t >= 5 * cfg.bumpless_time
    # (the lead's own state differs from the fresh one's: 3 mrad left at 10 s, < 0.1 mrad at 60 s)
    assert np.max(np.abs(mine[late] - theirs[late])) < 5e-3
    assert abs(mine[-1] - theirs[-1]) < 1e-4
    assert abs(z[-1] - TARGET) < 0.1


def test_changed_lead_alone_takes_effect_on_reconfigure():
    """Only the lead changes (gain 1 -> 1.8): the lead's output afterwards is that of the new
    lead, 1.8 x the old one's at steady input, not the old lead's."""
    cfg = paper_controller_config(mode='fuzzy_lead')
    new = paper_controller_config(mode='fuzzy_lead', **{'lead.gain': 1.8})
    ctrl = DualLoopController(cfg, DT)
    for _ in range(10):
        ctrl.update(10.2, 10.0, 0.0)
    ctrl.reconfigure(new)
    assert ctrl._lead.config == new.lead
    for _ in range(2000):
        ctrl.update(10.2, 10.0, 0.0)
    f = ctrl.last.fuzzy_output
    assert f != 0.0
    assert ctrl.last.lead_output == pytest.approx(1.8 * f, rel=1e-6)


def test_bumpless_offset_after_a_switch_decays_with_bumpless_time():
    """At a switch the offset is exactly the jump; one bumpless_time later it is e^-1 of it."""
    cfg = paper_controller_config(mode='fuzzy')
    ctrl = DualLoopController(cfg, DT)
    ctrl.update(10.5, 10.0, 0.0)
    before = ctrl.last.pitch_reference
    ctrl.reconfigure(cfg.with_changes(u_gain=2 * cfg.u_gain))
    n = int(round(cfg.bumpless_time / DT))
    refs = []
    for _ in range(n + 1):
        ctrl.update(10.5, 10.0, 0.0)
        refs.append(ctrl.last.pitch_reference)
    nominal = 2 * before   # fuzzy: the pitch reference is -u_gain F(e), same e and de = 0
    assert refs[0] == pytest.approx(before, abs=1e-12)
    assert refs[n] - nominal == pytest.approx((before - nominal) * math.exp(-1.0), rel=1e-9)


def test_no_switch_before_the_first_update_leaves_no_offset():
    """reconfigure before any update: nothing to be bumpless to, the first output is the new
    configuration's."""
    cfg = paper_controller_config(mode='fuzzy')
    new = cfg.with_changes(u_gain=2 * cfg.u_gain)
    a = DualLoopController(cfg, DT)
    a.reconfigure(new)
    b = DualLoopController(new, DT)
    assert a.update(10.3, 10.0, 0.0) == b.update(10.3, 10.0, 0.0)
    assert a.last.pitch_reference == b.last.pitch_reference


# --- feed-forward ----------------------------------------------------------------------------

@pytest.mark.parametrize('speed', [3.0, 2.0])
def test_feedforward_is_minus_the_reference_rate_over_u(speed):
    """At the target (e = 0, de = 0, the fuzzy map gives 0) with z_ref_rate 0.3 m/s: the pitch
    reference is exactly the feed-forward -0.3 / U (nose down to follow a deepening target);
    off, it is 0."""
    for mode in MODES:
        on = paper_controller_config(mode=mode, **{'feedforward.enabled': True,
                                                   'feedforward.speed': speed})
        ctrl = DualLoopController(on, DT)
        ctrl.update(10.0, 10.0, 0.0, 0.3)
        assert ctrl.last.feedforward_pitch == -0.3 / speed
        assert ctrl.last.pitch_reference == pytest.approx(-0.3 / speed, abs=1e-12)
        off = DualLoopController(on.with_changes(feedforward=False), DT)
        off.update(10.0, 10.0, 0.0, 0.3)
        assert off.last.feedforward_pitch == 0.0
        assert off.last.pitch_reference == pytest.approx(0.0, abs=1e-12)


# --- internal signals ------------------------------------------------------------------------

def test_fuzzy_lead_signals_on_the_first_step():
    """e = 0.2 m from rest: fuzzy_output = u_gain F(e_gain e, 0), lead_output = the lead's
    first output for it, pitch_reference = -lead_output, pitch_error = theta - theta_ref,
    depth_error and its rate; mode fuzzy: no lead output, pitch_reference = -fuzzy_output."""
    cfg = paper_controller_config(mode='fuzzy_lead')
    ctrl = DualLoopController(cfg, DT)
    ctrl.update(10.2, 10.0, 0.05)
    f = cfg.u_gain * cfg.fuzzy_engine(cfg.e_gain * 0.2, 0.0)
    lead = LeadCompensator(cfg.lead, DT)(f)
    o = ctrl.last
    assert o.depth_error == pytest.approx(0.2, abs=1e-12) and o.depth_error_rate == 0.0
    assert o.fuzzy_output == pytest.approx(f, rel=1e-9) and f > 0.0
    assert o.lead_output == pytest.approx(lead, rel=1e-9)
    assert o.pitch_reference == pytest.approx(-lead, rel=1e-9)
    assert o.pitch_error == pytest.approx(0.05 + lead, rel=1e-9)
    # second step: de = (e1 - e0) / dt
    ctrl.update(10.2, 10.01, 0.05)
    assert ctrl.last.depth_error_rate == pytest.approx(-0.01 / DT, rel=1e-9)
    fz = DualLoopController(paper_controller_config(mode='fuzzy'), DT)
    fz.update(10.2, 10.0, 0.05)
    assert fz.last.lead_output == 0.0
    assert fz.last.pitch_reference == pytest.approx(-f, rel=1e-9)


def test_rate_limit_flag_and_unlimited_command():
    """From rest with a large error and a 0.5 rad/s rate limit: delta_s is prev + 0.5 dt, it is
    flagged rate limited (not saturated), and delta_s_unlimited is what the same controller
    without limits commands."""
    cfg = paper_controller_config(mode='fuzzy', delta_rate_limit=0.5)
    ctrl = DualLoopController(cfg, DT)
    d = ctrl.update(15.0, 10.0, 0.0)
    free = DualLoopController(cfg.with_changes(delta_rate_limit=0.0, delta_limit=100.0), DT)
    d_free = free.update(15.0, 10.0, 0.0)
    assert d == pytest.approx(0.5 * DT, rel=1e-12)
    assert d_free > 0.5 * DT
    o = ctrl.last
    assert o.delta_s_rate_limited and not o.delta_s_saturated
    assert o.delta_s_unlimited == pytest.approx(d_free, rel=1e-12)
    assert not free.last.delta_s_rate_limited and not free.last.delta_s_saturated
    # the other way: a shallower target, rate limited downwards
    up = DualLoopController(cfg, DT)
    assert up.update(5.0, 10.0, 0.0) == pytest.approx(-0.5 * DT, rel=1e-12)
    assert up.last.delta_s_rate_limited and not up.last.delta_s_saturated


def test_amplitude_saturation_flag_and_unlimited_command():
    """delta_limit 0.05 without a rate limit: delta_s = +-0.05 exactly, flagged saturated (not
    rate limited), delta_s_unlimited beyond the limit."""
    cfg = paper_controller_config(mode='fuzzy', delta_limit=0.05, delta_rate_limit=0.0)
    for z_ref, sign in ((15.0, 1.0), (5.0, -1.0)):
        ctrl = DualLoopController(cfg, DT)
        assert ctrl.update(z_ref, 10.0, 0.0) == sign * 0.05
        o = ctrl.last
        assert o.delta_s_saturated and not o.delta_s_rate_limited
        assert sign * o.delta_s_unlimited > 0.05
    small = DualLoopController(cfg, DT)
    small.update(10.001, 10.0, 0.0)
    assert not small.last.delta_s_saturated and not small.last.delta_s_rate_limited
    assert small.last.delta_s_unlimited == small.last.delta_s


def test_pitch_reference_limit_is_exact_and_flagged_both_ways():
    for z_ref, sign in ((30.0, -1.0), (-10.0, 1.0)):
        for mode in MODES:
            cfg = paper_controller_config(mode=mode, pitch_limit=0.05)
            ctrl = DualLoopController(cfg, DT)
            ctrl.update(z_ref, 10.0, 0.0)
            assert ctrl.last.pitch_reference == sign * 0.05
            assert ctrl.last.pitch_reference_saturated


def test_pitch_override_replaces_the_reference_and_is_left_without_a_bump():
    cfg = paper_controller_config(mode='fuzzy')
    ctrl = DualLoopController(cfg, DT)
    ctrl.update(10.2, 10.0, 0.0)
    ctrl.update(10.2, 10.0, 0.0, pitch_override=0.1)
    assert ctrl.last.pitch_reference == 0.1
    ctrl.update(10.2, 10.0, 0.0)
    assert ctrl.last.pitch_reference == pytest.approx(0.1, abs=1e-12)


# --- configuration checks --------------------------------------------------------------------

POSITIVE = ('e_gain', 'de_gain', 'feedforward_speed', 'pitch_limit', 'delta_limit',
            'bumpless_time', 'min_speed')
NON_NEGATIVE = ('fuzzy_integral_gain', 'fuzzy_integral_limit', 'delta_rate_limit', 'de_filter',
                'integral_band', 'lead_max_hf_gain', 'feedforward_lead_time')


@pytest.mark.parametrize('field', POSITIVE)
def test_positive_fields_refuse_zero_negative_and_non_finite(field):
    cfg = paper_controller_config()
    for bad in (0.0, -0.5, math.nan, math.inf):
        with pytest.raises(ConfigError, match=f'^{field}:'):
            cfg.with_changes(**{field: bad})
    cfg.with_changes(**{field: 0.2})


@pytest.mark.parametrize('field', NON_NEGATIVE)
def test_non_negative_fields_refuse_negative_and_non_finite(field):
    cfg = paper_controller_config()
    for bad in (-0.5, -1e-9, math.nan, -math.inf):
        with pytest.raises(ConfigError, match=f'^{field}:'):
            cfg.with_changes(**{field: bad})
    assert getattr(cfg.with_changes(**{field: 0.0}), field) == 0.0


@pytest.mark.parametrize('field', ('u_gain',))
def test_finite_fields_refuse_non_finite(field):
    cfg = paper_controller_config()
    for bad in (math.nan, math.inf):
        with pytest.raises(ConfigError, match=f'^{field}:'):
            cfg.with_changes(**{field: bad})


def test_mode_and_dt_checks():
    cfg = paper_controller_config()
    with pytest.raises(ConfigError, match='^mode:'):
        cfg.with_changes(mode='bang_bang')
    for dt in (0.0, -DT, math.nan):
        with pytest.raises(ConfigError, match='^dt:'):
            DualLoopController(cfg, dt)


def test_lead_high_frequency_gain_bound():
    """|K| / alpha = 1 / 0.1 = 10 in the paper's lead: refused under a bound of 9.9, accepted
    at 10 and without a bound."""
    cfg = paper_controller_config()
    hf = abs(cfg.lead.gain) / cfg.lead.alpha
    with pytest.raises(ConfigError, match='^lead.alpha:'):
        cfg.with_changes(lead_max_hf_gain=0.99 * hf)
    cfg.with_changes(lead_max_hf_gain=hf)
    cfg.with_changes(lead_max_hf_gain=0.0)


def test_heave_feedforward_needs_the_observer():
    cfg = default_controller_config()
    assert cfg.observer.enabled
    with pytest.raises(ConfigError, match='^heave_feedforward:'):
        cfg.with_changes(observer=cfg.observer.__class__(enabled=False))


# --- speed scheduling ------------------------------------------------------------------------

def _sched_cfg(mode, **kw):
    return default_controller_config(mode=mode, **{
        'reference.enabled': False, 'observer.enabled': False, 'heave_feedforward': False,
        'feedforward.lead_time': 0.0, 'fuzzy.integral_gain': 0.0, 'outer_pid.ki': 0.0, **kw})


@pytest.mark.parametrize('mode', ('fuzzy', 'pid'))
def test_speed_scheduling_scales_the_outer_loop_by_design_speed_over_u(mode):
    """e = 0.1 m at rest: with the measured speed U the outer output is scaled by U0 / U
    (U0 = feedforward_speed 3); None is the design speed; below min_speed U is floored;
    with scheduling off the speed is ignored."""
    cfg = _sched_cfg(mode)
    assert cfg.feedforward_speed == 3.0 and 0.1 < cfg.min_speed < 3.0

    def ref(c, speed):
        ctrl = DualLoopController(c, DT)
        ctrl.update(10.1, 10.0, 0.0, speed=speed)
        return ctrl.last.pitch_reference, ctrl.last.speed

    base, u0 = ref(cfg, None)
    assert u0 == 3.0 and base < 0.0
    fast, u = ref(cfg, 6.0)
    assert u == 6.0 and fast == pytest.approx(base * 0.5, rel=1e-12)
    slow, u = ref(cfg, 0.1)
    assert u == cfg.min_speed and slow == pytest.approx(
        max(base * 3.0 / cfg.min_speed, -cfg.pitch_limit), rel=1e-12)
    off, _ = ref(cfg.with_changes(speed_scheduling=False), 6.0)
    assert off == pytest.approx(base, rel=1e-12)


def test_paper_and_vehicle_path_agree_without_extras():
    """Speed scheduling on but no speed given: the vehicle path gives the same commands as the
    paper path (scale 1, U = feedforward_speed) on a short closed-loop run."""
    for mode in MODES:
        cfg = _sched_cfg(mode, **{'feedforward.enabled': False})
        plain = DualLoopController(cfg.with_changes(speed_scheduling=False), DT)
        sched = DualLoopController(cfg, DT)
        assert sched._vehicle and not plain._vehicle
        plant = DepthPlanePlant(MODEL, DT)
        for k in range(500):
            m = plant.measure()
            a = plain.update(12.0, m.depth, m.pitch)
            b = sched.update(12.0, m.depth, m.pitch)
            assert a == pytest.approx(b, abs=1e-12)
            assert plain.last.pitch_reference_saturated == sched.last.pitch_reference_saturated
            plant.step(a)


# --- outer integral (paper path: fuzzy; vehicle path: pid with the observer) ----------------

def test_fuzzy_integral_accumulates_within_its_limit():
    """Mode fuzzy, integral gain 0.02 rad/(m s), limit 0.004 rad, constant e = 0.1 m (de = 0):
    pitch_reference_n = -(u_gain F(e_gain e, 0) + min(n g e dt, limit)) after n updates."""
    cfg = paper_controller_config(mode='fuzzy', **{'fuzzy.integral_gain': 0.02,
                                                   'fuzzy.integral_limit': 0.004})
    ctrl = DualLoopController(cfg, DT)
    f = cfg.u_gain * cfg.fuzzy_engine(cfg.e_gain * 0.1, 0.0)
    for n in range(200):
        ctrl.update(10.1, 10.0, 0.0)
        i = min(n * 0.02 * 0.1 * DT, 0.004)
        assert ctrl.last.pitch_reference == pytest.approx(-(f + i), rel=1e-9, abs=1e-15)
    # the other sign, limited at -limit
    ctrl = DualLoopController(cfg, DT)
    for n in range(200):
        ctrl.update(9.9, 10.0, 0.0)
    assert ctrl._integral == -0.004


def test_fuzzy_integral_is_held_while_the_pitch_reference_saturates_in_its_direction():
    """A 20 m error saturates the pitch reference (limit 0.2) nose down: the integral does not
    grow, in either direction; an integral that saturates it against a small opposite error
    unwinds; in the integral band 0.5 m it integrates only while |e| < 0.5."""
    cfg = paper_controller_config(mode='fuzzy', pitch_limit=0.2, **{
        'fuzzy.integral_gain': 0.02, 'fuzzy.integral_limit': 0.5})
    for z_ref in (30.0, -10.0):
        ctrl = DualLoopController(cfg, DT)
        for _ in range(100):
            ctrl.update(z_ref, 10.0, 0.0)
        assert ctrl.last.pitch_reference_saturated and ctrl._integral == 0.0
    ctrl = DualLoopController(cfg, DT)
    ctrl._integral = 0.4          # nose down beyond the limit, error slightly negative
    ctrl.update(9.95, 10.0, 0.0)
    assert ctrl.last.pitch_reference == -0.2 and ctrl.last.pitch_reference_saturated
    assert ctrl._integral == pytest.approx(0.4 - 0.02 * 0.05 * DT, rel=1e-12)
    ctrl = DualLoopController(cfg, DT)
    ctrl._integral = -0.4         # and nose up
    ctrl.update(10.05, 10.0, 0.0)
    assert ctrl.last.pitch_reference == 0.2
    assert ctrl._integral == pytest.approx(-0.4 + 0.02 * 0.05 * DT, rel=1e-12)
    banded = DualLoopController(cfg.with_changes(integral_band=0.5), DT)
    for _ in range(10):
        banded.update(10.6, 10.0, 0.0)
    assert banded._integral == 0.0
    banded.update(10.4, 10.0, 0.0)
    assert banded._integral == pytest.approx(0.02 * 0.4 * DT, rel=1e-9)


def _observer_pid(**kw):
    return default_controller_config(mode='pid', **{
        'reference.enabled': False, 'heave_feedforward': False, 'feedforward.enabled': False,
        'speed_scheduling': False, **kw})


def test_observer_pid_is_kp_e_plus_kd_de_plus_the_outer_integral():
    """Mode pid with the observer, vehicle level and still at 10 m (the estimate is exact):
    pitch_reference_n = -(kp e + ki n e dt) inside the integral band, the derivative term kd
    times z_ref_rate - z_dot_hat (here 0.2 - 0 with a reference rate given and no
    feed-forward)."""
    cfg = _observer_pid()
    g = cfg.outer_pid
    assert g.ki > 0.0 and cfg.integral_band == 0.5
    ctrl = DualLoopController(cfg, DT)
    for n in range(100):
        ctrl.update(10.3, 10.0, 0.0, pitch_rate=0.0)
        assert ctrl.last.depth_estimate == pytest.approx(10.0, abs=1e-12)
        assert ctrl.last.pitch_reference == pytest.approx(-(g.kp * 0.3 + g.ki * n * 0.3 * DT),
                                                          rel=1e-9)
    out = DualLoopController(cfg, DT)
    for n in range(10):
        out.update(10.7, 10.0, 0.0)
    assert out._outer.integral == 0.0   # outside the band
    assert out.last.pitch_reference == pytest.approx(-g.kp * 0.7, rel=1e-9)
    rate = DualLoopController(cfg, DT)
    rate.update(10.0, 10.0, 0.0, 0.2)
    assert rate.last.depth_error_rate == pytest.approx(0.2, abs=1e-12)
    assert rate.last.pitch_reference == pytest.approx(-g.kd * 0.2, rel=1e-9)


def test_observer_pid_integral_is_held_at_saturation_and_limited():
    """The outer loop is the Pid class on the observer path too: with clamp anti-windup the
    integral does not grow while the pitch reference is saturated in the direction the error
    pushes (the PID's output range is the one that keeps the pitch reference in its limit);
    with back-calculation it is pulled back to the limit."""
    cfg = _observer_pid(integral_band=0.0)
    clamp = cfg.with_changes(outer_pid=replace(cfg.outer_pid, anti_windup='clamp'))
    ctrl = DualLoopController(clamp, DT)
    for _ in range(50):
        ctrl.update(20.0, 10.0, 0.0)
    assert ctrl.last.pitch_reference == -cfg.pitch_limit and ctrl._outer.integral == 0.0
    big = DualLoopController(clamp.with_changes(pitch_limit=1.0, outer_pid=replace(
        clamp.outer_pid, kp=0.01, ki=1.0)), DT)
    for _ in range(200):
        big.update(12.0, 10.0, 0.0)
    # The integral stops where kp e + I reaches the limit (within one step's growth).
    assert big._outer.integral == pytest.approx(1.0 - 0.01 * 2.0, abs=2.0 * DT)
    assert big.last.pitch_reference_saturated and big.last.pitch_reference == -1.0
    back = DualLoopController(cfg.with_changes(pitch_limit=1.0, outer_pid=replace(
        cfg.outer_pid, kp=0.01, ki=1.0, anti_windup='back_calculation', tracking_time=0.1)),
        DT)
    for _ in range(400):
        back.update(12.0, 10.0, 0.0)
    # Equilibrium of back-calculation: u - u_sat = ki e Tt, so I = 1 + ki e Tt - kp e.
    assert back._outer.integral == pytest.approx(1.0 + 1.0 * 2.0 * 0.1 - 0.01 * 2.0, rel=1e-6)


# --- feed-forward of the vehicle path ---------------------------------------------------------

def test_heave_feedforward_is_the_heave_estimate_over_u():
    """Level and sinking at 0.05 m/s: the feed-forward is w_hat / U (nose up... as a pitch
    that cancels the heave: positive), with U the measured speed when scheduled."""
    for speed, u in ((None, 3.0), (2.0, 2.0)):
        cfg = _observer_pid(heave_feedforward=True, speed_scheduling=speed is not None)
        ctrl = DualLoopController(cfg, DT)
        for k in range(1500):
            ctrl.update(10.0 + 0.05 * k * DT, 10.0 + 0.05 * k * DT, 0.0, speed=speed)
        o = ctrl.last
        assert o.heave_estimate == pytest.approx(0.05, abs=2e-3)
        assert o.feedforward_pitch == pytest.approx(o.heave_estimate / u, rel=1e-12)


def test_feedforward_lead_time_adds_the_reference_acceleration():
    """With the reference model: theta_ff = -(z_r_dot + T z_r_ddot) / U on every step of a
    step response (the reference accelerates first, then brakes)."""
    cfg = default_controller_config(mode='fuzzy', heave_feedforward=False)
    t_lead = cfg.feedforward_lead_time
    assert t_lead > 0.0 and cfg.feedforward and cfg.reference.enabled
    ctrl = DualLoopController(cfg, DT)
    seen = 0
    for k in range(500):
        ctrl.update(15.0, 10.0, 0.0, speed=2.0)
        o = ctrl.last
        expect = -(o.reference_rate + t_lead * o.reference_accel) / 2.0
        assert o.feedforward_pitch == pytest.approx(expect, rel=1e-12, abs=1e-15)
        seen += o.reference_accel != 0.0
    assert seen > 10
    off = DualLoopController(cfg.with_changes(feedforward_lead_time=0.0), DT)
    for k in range(50):
        off.update(15.0, 10.0, 0.0, speed=2.0)
    assert off.last.reference_accel > 0.0
    assert off.last.feedforward_pitch == pytest.approx(-off.last.reference_rate / 2.0,
                                                       rel=1e-12)


def test_vehicle_path_uses_the_shaped_reference_and_the_estimates():
    """depth_error = reference_depth - depth_estimate, depth_error_rate = reference_rate -
    depth_rate_estimate; the reference's rate limit follows the scheduled speed
    (speed_margin U sin(pitch_limit)) and is max_rate without a speed."""
    cfg = default_controller_config(mode='fuzzy')
    c = cfg.reference
    for speed, vmax in ((1.0, c.speed_margin * math.sin(cfg.pitch_limit)), (None, c.max_rate)):
        ctrl = DualLoopController(cfg, DT)
        rates = []
        for k in range(int(60 / DT)):
            ctrl.update(60.0, 10.0 + 0.001 * k, 0.0, speed=speed)
            o = ctrl.last
            assert o.depth_error == pytest.approx(o.reference_depth - o.depth_estimate,
                                                  abs=1e-12)
            assert o.depth_error_rate == pytest.approx(o.reference_rate
                                                       - o.depth_rate_estimate, abs=1e-12)
            rates.append(o.reference_rate)
        assert max(rates) == pytest.approx(min(vmax, c.max_rate), rel=1e-12)


def test_reconfigure_keeps_or_renews_observer_and_reference():
    """An unchanged observer keeps its estimate across reconfigure; a changed one restarts;
    a new pitch_limit renews the reference (its speed-derived rate limit uses it)."""
    cfg = default_controller_config(mode='fuzzy')
    ctrl = DualLoopController(cfg, DT)
    for _ in range(5):
        ctrl.update(12.0, 10.0, 0.0, speed=2.0)
    obs, ref = ctrl._observer, ctrl._reference
    ctrl.reconfigure(cfg.with_changes(u_gain=2.0))
    assert ctrl._observer is obs and ctrl._reference is ref
    ctrl.reconfigure(cfg.with_changes(pitch_limit=0.2))
    assert ctrl._reference is not ref and ctrl._reference.pitch_limit == 0.2
    assert ctrl._observer is obs
    ctrl.reconfigure(cfg.with_changes(observer=replace(cfg.observer, depth_noise=0.05)))
    assert ctrl._observer is not obs and not ctrl._observer.started
    plain = DualLoopController(paper_controller_config(), DT)
    assert not plain._vehicle
    plain.reconfigure(paper_controller_config(speed_scheduling=True))
    assert plain._vehicle


def test_lead_starts_from_the_first_fuzzy_output_after_a_switch():
    """Switching to fuzzy_lead at a constant error: the lead starts in steady state at the
    fuzzy output (lead_output = K f, not the lead's transient from 0), and the fuzzy
    integral is cleared by the mode change."""
    cfg = paper_controller_config(mode='pid', **{'fuzzy.integral_gain': 0.02})
    ctrl = DualLoopController(cfg, DT)
    ctrl._integral = 0.05
    for _ in range(20):
        ctrl.update(10.2, 10.0, 0.0)
    ctrl.set_mode('fuzzy_lead')
    assert ctrl._integral == 0.0
    ctrl.update(10.2, 10.0, 0.0)
    o = ctrl.last
    assert o.lead_output == pytest.approx(cfg.lead.gain * o.fuzzy_output, rel=1e-12)
    ctrl.update(10.2, 10.0, 0.0)
    assert ctrl.last.lead_output == pytest.approx(cfg.lead.gain * o.fuzzy_output, rel=1e-9)


def test_change_of_error_filter():
    """de_filter T: the change of error is low-passed with alpha = dt / (T + dt): a 1 cm depth
    jump gives de = -alpha 0.01 / dt, then decays by (1 - alpha) per step."""
    cfg = paper_controller_config(mode='fuzzy', **{'fuzzy.de_filter': 9 * DT})
    ctrl = DualLoopController(cfg, DT)
    ctrl.update(10.0, 10.0, 0.0)
    assert ctrl.last.depth_error_rate == 0.0
    ctrl.update(10.0, 10.01, 0.0)
    assert ctrl.last.depth_error_rate == pytest.approx(-0.1 * 0.01 / DT, rel=1e-9)
    ctrl.update(10.0, 10.01, 0.0)
    assert ctrl.last.depth_error_rate == pytest.approx(-0.9 * 0.1 * 0.01 / DT, rel=1e-9)


def test_state_before_the_first_update_is_zero():
    """Before any update (what a node publishes first) every command and signal is 0, no
    flag is set and the vehicle-grade signals are NaN (not in use yet)."""
    o = DualLoopController(default_controller_config(), DT).last
    assert (o.delta_s, o.delta_s_unlimited, o.pitch_reference, o.pitch_error, o.depth_error,
            o.depth_error_rate, o.fuzzy_output, o.lead_output, o.feedforward_pitch) == (0.0,) * 9
    assert not (o.pitch_reference_saturated or o.delta_s_saturated or o.delta_s_rate_limited)
    assert all(math.isnan(v) for v in (o.reference_depth, o.reference_rate, o.reference_accel,
                                       o.depth_estimate, o.depth_rate_estimate,
                                       o.heave_estimate, o.speed))


def test_hold_restarts_the_observer_and_the_reference():
    """After hold() the observer and the reference restart from the next measurement: the
    depth estimate is the measured depth and the reference starts there, at rest."""
    cfg = default_controller_config(mode='fuzzy')
    ctrl = DualLoopController(cfg, DT)
    for _ in range(100):
        ctrl.update(15.0, 10.0, 0.0, speed=2.0)
    ctrl.hold(0.0)
    ctrl.update(15.0, 20.0, 0.01, speed=2.0)
    o = ctrl.last
    assert o.depth_estimate == 20.0
    assert abs(o.reference_depth - 20.0) <= 0.5 * cfg.reference.max_accel * DT ** 2 + 1e-12
    assert o.heave_estimate == 0.0


def test_lead_bound_below_one_is_enforced():
    """A bound below 1 is a bound too: K = 0.05, alpha = 0.1 (|K| / alpha = 0.5) is refused
    under 0.4."""
    cfg = paper_controller_config(**{'lead.gain': 0.05})
    with pytest.raises(ConfigError, match='^lead.alpha:'):
        cfg.with_changes(lead_max_hf_gain=0.4)
    cfg.with_changes(lead_max_hf_gain=0.6)


def test_renewed_reference_starts_at_the_depth_estimate():
    """A pitch_limit change renews the reference while the observer keeps running: the
    reference restarts at the filtered depth, not at the raw (here 0.5 m off) measurement."""
    cfg = default_controller_config(mode='fuzzy')
    ctrl = DualLoopController(cfg, DT)
    for _ in range(200):
        ctrl.update(10.0, 10.0, 0.0, speed=2.0)
    ctrl.reconfigure(cfg.with_changes(pitch_limit=0.25))
    ctrl.update(10.0, 10.5, 0.0, speed=2.0)
    o = ctrl.last
    assert abs(o.depth_estimate - 10.5) > 0.3
    assert abs(o.reference_depth - o.depth_estimate) <= 0.5 * cfg.reference.max_accel * DT ** 2


def test_vehicle_fuzzy_integral_adds_to_the_fuzzy_output():
    """Vehicle path, mode fuzzy, level and still at 10 m, target 10.3 m (in the 0.5 m band):
    pitch_reference_n = -(u_gain F(e_gain e, 0) + n g e dt)."""
    cfg = default_controller_config(mode='fuzzy', **{
        'reference.enabled': False, 'heave_feedforward': False, 'feedforward.enabled': False})
    g = cfg.fuzzy_integral_gain
    assert g > 0.0 and cfg.observer.enabled
    f = cfg.u_gain * cfg.fuzzy_engine(cfg.e_gain * 0.3, 0.0)
    ctrl = DualLoopController(cfg, DT)
    for n in range(100):
        ctrl.update(10.3, 10.0, 0.0)
        assert ctrl.last.pitch_reference == pytest.approx(-(f + n * g * 0.3 * DT), rel=1e-9)
