"""tune's design, pure (no simulator): the vectorised inner grid, the outer loop through the
inner loop as it tracks, the pitch limit from the whole fin and the overlay's own
holdable-pitch table (families: grid screen, design at a point, outer reference path,
overlay)."""

from dataclasses import replace
import math

import numpy as np
import pytest

from auv_depth_control.autotune import (
    _factor_order,
    Actuator,
    Criteria,
    design_inner_at,
    design_outer,
    extrapolate,
    fin_loop_margins,
    GAIN_FACTORS,
    grid_inner,
    LinearPoint,
    OuterPath,
    overlay,
    StepCheck,
    Targets,
    TD_CROSSOVER,
    tune_family,
    W,
    ZERO_FRACTION,
)
from auv_depth_control.design import inner_margins, PitchPlant, SCHEDULE_TARGETS
from auv_depth_control.exceptions import ConfigError
from auv_depth_control.model import model_from_preset
from auv_depth_control.parameters.controller import CONTROLLER_PARAMS
from auv_depth_control.pid import PidGains

ACT, TG = Actuator(), Targets()
NAMES = {s.name for s in CONTROLLER_PARAMS}


def _point(preset):
    m = model_from_preset(preset)
    return LinearPoint.from_model(-m.coefficients[3], m), m


# -- grid screen --------------------------------------------------------------------------

@pytest.mark.parametrize('preset', ['table1', 'paper_eq8_9'])
def test_every_screened_candidate_the_design_takes_meets_the_margins(preset):
    """The screen's margins agree with design.inner_margins (6000-point grid, every
    crossover) on the candidates it ranks first: PM, GM and DM within 2 % of the targets'
    bounds (the screen's grid has 700 points), and each keeps its integral zero at most
    ZERO_FRACTION of the crossover and its derivative time at most TD_CROSSOVER / crossover."""
    pt, _ = _point(preset)
    plant = pt.pitch_plant()
    cands = grid_inner(plant, ACT, TG, 0.02, 0.05, (0.01, 500.0), 1e9)
    assert len(cands) > 20
    kis = [ki for ki, _ in cands]
    assert kis == sorted(kis, reverse=True)
    for _, g in cands[:10]:
        m = inner_margins(plant, g, ACT.time_constant, 0.02, ACT.latency,
                          SCHEDULE_TARGETS['rate_x'])
        assert m.phase_margin_deg >= 0.98 * TG.pm
        assert m.gain_margin_db >= 0.98 * TG.gm
        assert m.delay_margin_s >= 0.98 * TG.dm
        assert g.ki / g.kp <= ZERO_FRACTION * m.crossover * 1.02
        assert g.kd / g.kp * m.crossover <= TD_CROSSOVER * 1.02


def test_the_screen_refuses_a_gain_that_encircles_minus_one_on_a_stable_plant():
    """A stable plant with a loop gain far above its phase crossover: |GM| alone (either
    way) would call it 40 dB; the screen asks every phase crossover to be below 1."""
    pt, _ = _point('table1')
    plant = pt.pitch_plant()
    big = grid_inner(plant, ACT, TG, 0.02, 0.05, (100.0, 120.0), 1e9)
    assert big == []


def test_design_at_a_point_meets_the_targets_and_is_stable_on_its_corners():
    pt, _ = _point('table1')
    g, m, ok = design_inner_at(pt, ACT, TG, 0.02, 0.2)
    assert ok and m.stable
    assert m.phase_margin_deg >= TG.pm - 0.05 and m.gain_margin_db >= TG.gm - 0.05
    assert m.delay_margin_s >= TG.dm - 1e-3
    # The integral zero well below the crossover (MIGO alone put it at 2.25 rad/s on
    # table1, above a 2 rad/s crossover: 7.7 % overshoot on a 1 m step).
    assert g.ki / g.kp <= ZERO_FRACTION * m.crossover * 1.02


# -- outer loop: the pitch reference does not pass through the inner derivative -----------

def test_the_outer_loop_sees_the_inner_reference_path_without_its_derivative():
    """With derivative on the measurement, theta_ref reaches the fin through kp + ki / s:
    the outer margins of fixed gains are those of C_o z/delta_s (kp + ki/s) A e^-sd / (1 + L),
    computed here by hand, and differ from the error-form ones."""
    pt, _ = _point('table1')
    g = PidGains(kp=3.0, ki=1.5, kd=4.0, derivative_filter=0.05, name='inner_pid')
    outer = PidGains(kp=0.12, ki=0.006, kd=0.12, name='outer_pid')
    _, (m_meas,) = design_outer([(pt, g)], 0, ACT, TG, fixed=outer)
    s = 1j * W
    g_th, g_z = pt.responses(W)
    cap = (g.kp + g.ki / s + g.kd * s / (0.05 * s + 1.0)) / (0.1 * s + 1.0) * np.exp(
        -s * (0.01 + ACT.latency))
    ref = (g.kp + g.ki / s) / (0.1 * s + 1.0) * np.exp(-s * (0.01 + ACT.latency))
    loop = (outer.kp + outer.ki / s + outer.kd * s) * g_z * ref / (1.0 - cap * g_th)
    from auv_depth_control.design import margins
    want = margins(loop, W)
    assert m_meas.phase_margin_deg == pytest.approx(want.phase_margin_deg, abs=0.1)
    assert m_meas.crossover == pytest.approx(want.crossover, rel=1e-3)
    from dataclasses import replace
    _, (m_err,) = design_outer([(pt, replace(g, derivative_on='error'))], 0, ACT, TG,
                               fixed=outer)
    assert abs(m_err.phase_margin_deg - m_meas.phase_margin_deg) > 1.0


# -- the reference limits and the overlay ---------------------------------------------------

def test_pitch_limit_is_the_pitch_the_whole_fin_holds_and_the_overlay_has_its_own_table():
    """table1: theta/delta_s(0) = 0.6, so 0.4 rad of fin holds 0.24 rad (half the fin,
    before, gave 0.12 rad and a 0.31 m/s dive rate, below the issue-9 sinusoid's 0.52 m/s);
    the overlay's hold_pitch table is this vehicle's, not the shipped REMUS 100's."""
    pt, m = _point('table1')
    res = tune_family([(pt, m, 0.0)])
    k_dc = m.coefficients[2] / m.coefficients[1]
    assert res.pitch_limit == pytest.approx(k_dc * ACT.limit, rel=1e-6)
    assert res.max_rate == pytest.approx(0.87 * 3.0 * math.sin(res.pitch_limit))
    assert res.max_rate > 2 * math.pi * 5.0 / 60.0
    p, _ = overlay(res, NAMES)
    assert p['reference.hold_pitch.enabled'] is True
    assert p['reference.hold_pitch.speeds'] == [3.0]
    assert p['reference.hold_pitch.pitch'] == [pytest.approx(res.pitch_limit, abs=1e-4)]
    # eq8_9's fin is ten times as effective: capped at the pitch limit's ceiling.
    pt9, m9 = _point('paper_eq8_9')
    assert tune_family([(pt9, m9, 0.0)]).pitch_limit == pytest.approx(0.31)


def test_inner_scale_keeps_the_shape_and_outer_can_be_kept():
    pt, m = _point('table1')
    res = tune_family([(pt, m, 0.0)])
    low = tune_family([(pt, m, 0.0)], inner_scale={3.0: 0.7}, outer=res.outer)
    a, b = res.points[0].inner, low.points[0].inner
    assert (b.kp, b.ki, b.kd) == pytest.approx((0.7 * a.kp, 0.7 * a.ki, 0.7 * a.kd))
    assert low.outer == res.outer


def test_the_design_of_a_point_is_fast():
    """The grid design replaced a differential evolution (about 25 s a point under load):
    three presets' points in well under the old time of one (generous bound for a loaded
    machine: the grid takes about 1 s a point idle)."""
    import time
    t0 = time.process_time()
    for preset in ('table1', 'paper_eq8_9', 'paper_eq6'):
        pt, _ = _point(preset)
        design_inner_at(pt, ACT, TG, 0.02, 0.2)
    assert time.process_time() - t0 < 20.0


def test_pitch_plant_response_matches_the_structured_model():
    """Guard of the screen's plant: PitchPlant of table1 is b / (s^2 - a_q s - a_theta)."""
    pt, m = _point('table1')
    a_q, a_t, b, _ = m.coefficients
    s = 1j * np.array([0.1, 1.0, 10.0])
    assert np.allclose(pt.pitch_plant().response(s), b / (s * s - a_q * s - a_t))
    assert isinstance(pt.pitch_plant(), PitchPlant)


# -- the loop the vehicle closes (heave-pitch fit, both loops closed) ----------------------

# The heave-pitch fit identify wrote from a bag of the REMUS 100 at 2.5 m/s (states w, q,
# theta; Munk-unstable: real poles 1.42 and 0.15 rad/s open loop).
REMUS_25 = LinearPoint(
    2.5, np.array([[-1.3026271, 0.9806981, 0.0208128], [7.4732382, -0.8211771, -0.7089724],
                   [0.0, 1.0, 0.0]]),
    np.array([-0.7840580, -4.4174952, 0.0]), np.array([1.0, 0.0, -2.4999410]))


def _closed_loop_poles(pt, g, outer, tau):
    """Eigenvalues of the cascade without delay, built state by state: plant x, depth z,
    fin d (lag tau), the inner PID's integral of its error (theta - ratio v in the loop's
    sign) and derivative filter on theta, the outer integral on z; u = C theta - ratio
    C_ref v, v = C_o z."""
    n = len(pt.b)
    a_o, r = outer.gains, outer.ratio
    iz, i_d, ie, ixd, iiz = n, n + 1, n + 2, n + 3, n + 4
    k = n + 5
    e = np.eye(k)
    m = np.zeros((k, k))
    m[:n, :n], m[:n, i_d] = pt.a, pt.b
    m[iz, :n] = pt.depth_row
    th = e[n - 1]
    z_dot = np.zeros(k)
    z_dot[:n] = pt.depth_row
    v = a_o.kp * e[iz] + a_o.ki * e[iiz] + a_o.kd * z_dot
    u = (g.kp * (th - r * v) + g.ki * e[ie]
         + g.kd / g.derivative_filter * (th - e[ixd]))
    m[i_d] = (u - e[i_d]) / tau
    m[ie], m[ixd], m[iiz] = th - r * v, (th - e[ixd]) / g.derivative_filter, e[iz]
    return np.linalg.eigvals(m)


def test_the_fin_loop_stability_is_the_cascade_s_own():
    """fin_loop_margins judges the loop broken at the fin with both loops closed on the full
    heave-pitch form: its Nyquist verdict is the sign of the cascade's closed-loop poles,
    built here state by state (no delay), for gains on both sides of the REMUS's minimum
    gain (the pitch-only design cannot see it: it calls every one of these stable)."""
    g0 = PidGains(kp=0.194, ki=0.177, kd=0.673, derivative_filter=0.05, name='inner_pid')
    outer = OuterPath(PidGains(kp=0.17, ki=0.0055, kd=0.34, name='outer_pid'), 1.5 / 2.5)
    act = Actuator(latency=0.0)
    verdicts = []
    for c in (0.5, 1.0, 1.5, 2.0, 3.0, 6.0):
        g = PidGains(kp=c * g0.kp, ki=c * g0.ki, kd=c * g0.kd, derivative_filter=0.05,
                     name='inner_pid')
        m = fin_loop_margins(REMUS_25, g, outer, act, dt=1e-9)
        poles = _closed_loop_poles(REMUS_25, g, outer, act.time_constant)
        assert m.stable == bool(np.max(poles.real) < 0.0), (c, poles)
        assert inner_margins(REMUS_25.pitch_only().pitch_plant(), g, 0.1, 1e-9).stable
        verdicts.append(m.stable)
    assert True in verdicts and False in verdicts


def test_the_gain_factors_of_a_heave_pitch_point_are_ranked_on_the_fin_loop():
    """A heave-pitch point's factors: the fin loop's stable ones first by Ms (the REMUS at
    2.5 m/s: the design's own gains are unstable on it, which the 0.43 m limit cycle of the
    nonlinear check showed); a pitch fit keeps GAIN_FACTORS' order."""
    res = tune_family([(REMUS_25, model_from_preset('table1'), 0.03)])
    order = _factor_order(res, res.points[0])
    st = [m.stable for _, _, m in order]
    assert st == sorted(st, reverse=True) and st[0]
    ms = [m.ms for _, _, m in order if m.stable]
    assert ms == sorted(ms)
    assert not order[[c for c, _, _ in order].index(1.0)][2].stable
    pt, m = _point('table1')
    res = tune_family([(pt, m, 0.0)])
    assert [c for c, _, _ in _factor_order(res, res.points[0])] == list(GAIN_FACTORS)


def test_the_check_criteria_name_what_acceptance_checks():
    """issue9 also bounds the 1 m step's overshoot and the heave peak (a weak-fin vehicle
    met the 10 m step and overshot 1 m by 4.8 %); issue13 the 10 m step only."""
    ck = StepCheck(overshoot=0.3, hold_p2p=0.01, max_pitch=0.3, overshoot_1m=4.82,
                   heave_peak=0.15)
    assert not ck.met(Criteria.named('issue9'))
    assert ck.met(Criteria.named('issue13'))
    assert replace(ck, overshoot_1m=1.0).met(Criteria())
    assert not replace(ck, overshoot_1m=1.0, heave_peak=0.2006).met(Criteria())
    assert not replace(ck, overshoot=math.inf).met(Criteria.named('issue13'))
    with pytest.raises(ConfigError, match='--criteria'):
        Criteria.named('issue99')


def test_a_point_scaled_to_another_speed_follows_u_and_u_squared():
    """--extrapolate's model: the REMUS 100's fit at 2.5 m/s scaled to 1.0 m/s is its fit at
    1.0 m/s within 2 % on every dynamics term (both identified from bags of the nonlinear
    REMUS); the scaled point is wide-interval and a speed too far or identified already is
    refused with its reason."""
    fit_10 = LinearPoint(
        1.0, np.array([[-0.5210365, 0.3922594, 0.0210137], [3.0093391, -0.3348023, -0.7116985],
                       [0.0, 1.0, 0.0]]),
        np.array([-0.1253249, -0.7059250, 0.0]), np.array([1.0, 0.0, -0.9998411]))
    s = REMUS_25.at_speed(1.0)
    assert np.allclose(s.a, fit_10.a, rtol=0.02, atol=1e-3)
    assert np.allclose(s.b, fit_10.b, rtol=0.02)
    assert s.depth_row[-1] == pytest.approx(-1.0, rel=1e-3)
    m = model_from_preset('table1')
    fam = extrapolate([(REMUS_25, m, 0.03)], [1.5])
    assert [f[0].speed for f in fam] == [2.5, 1.5] and fam[1][2] == 0.5
    with pytest.raises(ConfigError, match='identified already'):
        extrapolate([(REMUS_25, m, 0.03)], [2.5])
    with pytest.raises(ConfigError, match='at most'):
        extrapolate([(REMUS_25, m, 0.03)], [0.5])
