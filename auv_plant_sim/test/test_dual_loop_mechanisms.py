"""Mechanism tests of the dual-loop autopilot (auv_depth_control.dual_loop): what each mechanism
must achieve, not only that nothing jumps.

Families: switches reach the new response (after set_mode / reconfigure the pitch reference
converges to that of a controller started in the new configuration, fed the same measurements,
and the vehicle reaches the target), feed-forward (on / off, sign, division by U), internal
signals on cases with a known answer (fuzzy and lead output, pitch error, saturation and rate
flags, delta_s_unlimited), configuration checks (every positivity check names its field), speed
scheduling (given vs None vs floored).
"""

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
    assert cfg.feedforward_speed == 3.0 and cfg.min_speed == 0.5

    def ref(c, speed):
        ctrl = DualLoopController(c, DT)
        ctrl.update(10.1, 10.0, 0.0, speed=speed)
        return ctrl.last.pitch_reference, ctrl.last.speed

    base, u0 = ref(cfg, None)
    assert u0 == 3.0 and base < 0.0
    fast, u = ref(cfg, 6.0)
    assert u == 6.0 and fast == pytest.approx(base * 0.5, rel=1e-12)
    slow, u = ref(cfg, 0.1)
    assert u == 0.5 and slow == pytest.approx(max(base * 6.0, -cfg.pitch_limit), rel=1e-12)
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
