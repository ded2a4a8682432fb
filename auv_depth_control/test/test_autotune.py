"""tune's design, pure (no simulator): the vectorised inner grid, the outer loop through the
inner loop as it tracks, the pitch limit from the whole fin and the overlay's own
holdable-pitch table (families: grid screen, design at a point, outer reference path,
overlay)."""

import math

import numpy as np
import pytest

from auv_depth_control.autotune import (
    Actuator,
    design_inner_at,
    design_outer,
    grid_inner,
    LinearPoint,
    overlay,
    Targets,
    TD_CROSSOVER,
    tune_family,
    W,
    ZERO_FRACTION,
)
from auv_depth_control.design import inner_margins, PitchPlant, SCHEDULE_TARGETS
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
