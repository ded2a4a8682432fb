"""Tests of the loop-design module (auv_depth_control.design).

Families: margins (textbook loops: an integrator with a delay has PM 90 deg - w_c T and delay
margin pi/2 - T; a known gain margin), the paper's configuration (the inner Z-N loop's 21 deg,
and 9 deg with the 0.1 s lag, the numbers of issue 9), describing function (a rate limiter is
linear below its onset, lags beyond it), vehicle (the shipped vehicle configuration keeps PM >=
45 deg and GM >= 6 dB in both loops on every plant of the robustness set).
"""

import math

import numpy as np
from numpy.testing import assert_allclose
import pytest

from auv_depth_control.design import loop_margins, margins, rate_limiter_df, robust_models, W
from auv_depth_control.model import model_from_preset
from auv_depth_control.parameters.controller import (
    default_controller_config,
    paper_controller_config,
)

MODEL = model_from_preset('table1')


def test_integrator_with_delay():
    """L = e^{-0.2 s} / s: crossover 1 rad/s, PM = 90 - 0.2 rad, DM = pi/2 - 0.2 s; GM at
    the phase crossover w = pi / 0.4: 20 log10(w) (grid: 0.1 %)."""
    s = 1j * W
    m = margins(np.exp(-0.2 * s) / s)
    assert_allclose(m.crossover, 1.0, rtol=1e-3)
    assert_allclose(m.phase_margin_deg, 90.0 - math.degrees(0.2), rtol=1e-3)
    assert_allclose(m.delay_margin_s, math.pi / 2 - 0.2, rtol=1e-3)
    assert_allclose(m.gain_margin_db, 20 * math.log10(math.pi / 0.4), rtol=2e-3)


def test_paper_inner_loop_margins_match_issue_9():
    """The Z-N inner loop: PM 21 deg with an ideal actuator, 9 deg with the 0.1 s lag."""
    cfg = paper_controller_config(mode='pid')
    assert_allclose(loop_margins(cfg, MODEL, 0.0).inner.phase_margin_deg, 21.3, atol=0.5)
    assert_allclose(loop_margins(cfg, MODEL, 0.1).inner.phase_margin_deg, 9.3, atol=0.5)


def test_rate_limiter_describing_function():
    """Below its onset (peak rate <= limit) a rate limiter is linear (gain 1, no lag); at twice
    its onset the output is a triangle wave of amplitude pi/4 ... it lags (phase < -20 deg)
    and its gain drops below 1."""
    assert rate_limiter_df(0.9) == 1.0
    n = rate_limiter_df(2.0, 512)
    assert abs(n) < 1.0 and math.degrees(np.angle(n)) < -20.0


@pytest.mark.parametrize('mode', ['pid', 'fuzzy'])
def test_vehicle_margins_on_the_robustness_set(mode):
    """PM >= 45 deg and GM >= 6 dB, both loops, with the 0.1 s lag, on all 11 plants (the
    measured speed scheduled: the outer loop sees the nominal U)."""
    cfg = default_controller_config(mode=mode)
    for m in robust_models(MODEL):
        lm = loop_margins(cfg, m, 0.1, 0.02, 0.5)
        for loop in (lm.inner, lm.outer):
            assert loop.phase_margin_deg >= 45.0 and loop.gain_margin_db >= 6.0


# --- the inner loop over the speed envelope (issue 17) ---------------------------------------

from auv_depth_control.design import (  # noqa: E402
    inner_margins,
    PitchPlant,
    scaled_schedule,
    schedule_gains,
    SCHEDULE_TARGETS,
)
from auv_depth_control.pid import PidGains  # noqa: E402

GAINS = PidGains(kp=1.806, ki=1.736, kd=2.002, derivative_filter=0.05)


def test_inner_margins_agree_with_the_single_crossover_margins_on_a_stable_plant():
    """On table1 (stable, one crossover) inner_margins gives the margins of ``margins`` (PM,
    GM, DM to the grid's precision) and calls the loop stable."""
    m = inner_margins(PitchPlant.from_model(MODEL), GAINS, 0.1, 0.02)
    ref = loop_margins(default_controller_config(), MODEL, 0.1, 0.02).inner
    assert m.stable
    assert_allclose(m.phase_margin_deg, ref.phase_margin_deg, atol=0.2)
    assert_allclose(m.gain_margin_db, ref.gain_margin_db, atol=0.2)
    assert_allclose(m.delay_margin_s, ref.delay_margin_s, rtol=1e-2)


def test_latency_makes_the_inner_loop_unstable_beyond_its_delay_margin():
    """The delay margin is the latency that destabilizes: DM - 5 ms of extra latency keeps the
    loop stable (Nyquist), DM + 5 ms does not."""
    p = PitchPlant.from_model(model_from_preset('paper_eq8_9'))
    dm = inner_margins(p, GAINS, 0.1, 0.02).delay_margin_s
    assert 0.01 < dm < 1.0
    assert inner_margins(p, GAINS, 0.1, 0.02, latency=dm - 0.005).stable
    assert not inner_margins(p, GAINS, 0.1, 0.02, latency=dm + 0.005).stable


def test_an_unstable_plant_needs_gain_and_its_lower_gain_margin_is_reported():
    """theta'' = +theta + b delta (an unstable pitch): PD stabilizes it, too little gain does
    not; the smallest destabilizing gain change is a reduction (gain_margin_down)."""
    p = PitchPlant(np.array([[0.0, 1.0], [1.0, 0.0]]), np.array([-1.0, 0.0]),
                   np.array([0.0, 1.0]), 'unstable', 1.0)
    assert p.unstable_poles() == 1
    good = inner_margins(p, PidGains(kp=3.0, ki=0.0, kd=1.5, derivative_filter=0.02), 0.0,
                         0.002)
    assert good.stable and good.gain_margin_down
    assert_allclose(good.gain_margin_db, 20 * math.log10(3.0), atol=0.1)   # kp 3 -> 1
    weak = inner_margins(p, PidGains(kp=0.5, ki=0.0, kd=1.5, derivative_filter=0.02), 0.0,
                         0.002)
    assert not weak.stable


def test_scaled_schedule_follows_the_fin_moment_and_is_capped():
    """On plants whose fin moment grows with U^2 the carried gains fall as (U_a / U)^2 above
    the anchor speed and stay at the anchor gains below it (cap 1)."""
    plants = []
    for u in (1.0, 1.5, 3.0):
        b = -0.4 * u * u
        plants.append(PitchPlant(np.array([[-0.5, -0.7], [1.0, 0.0]]), np.array([b, 0.0]),
                                 np.array([0.0, 1.0]), f'p{u}', u))
    sp, kp, ki, kd = scaled_schedule(GAINS, 1.5, plants)
    assert sp == (1.0, 1.5, 3.0)
    assert kp[0] == kp[1] == round(GAINS.kp, 4)
    assert_allclose(kp[2] / kp[1], 0.25, rtol=1e-3)
    g = schedule_gains(sp, kp, ki, kd, 2.25)
    assert_allclose(g.kp, 0.5 * (kp[1] + kp[2]))
    assert schedule_gains(sp, kp, ki, kd, 9.0).kp == kp[-1]   # clamped


def test_stated_targets():
    """The margins every design point is stated for (issue 17)."""
    t = SCHEDULE_TARGETS
    assert (t['pm'], t['gm'], t['dm'], t['latency']) == (45.0, 8.0, 0.15, 0.08)


def test_design_at_each_speed_point_meets_the_stated_margins():
    """design_inner at each speed point of a pitch plant whose fin moment grows with U^2
    (M_q ~ U, M_delta ~ U^2, a weak pitch stiffness): with the fin's lag, the hold, the
    80 ms latency budget and the rate limiter's describing function at 1.5x its onset, every
    point meets PM >= 45 deg, GM >= 8 dB and DM >= 0.15 s; the fixed gains carried to the
    fastest point do not (the reason for the schedule); the gains fall as the fin gains
    authority."""
    from auv_depth_control.design import (
        _score,
        design_inner,
        inner_margins,
        PitchPlant,
        SCHEDULE_TARGETS,
    )
    plants = [PitchPlant(np.array([[-0.6 * u, -0.25], [1.0, 0.0]]),
                         np.array([-0.35 * u * u, 0.0]), np.array([0.0, 1.0]), f'p{u}', u)
              for u in (1.0, 2.5)]
    kps = []
    for p in plants:
        g, m = design_inner(p, maxiter=15)
        assert m.stable, (p.name, m)
        assert m.phase_margin_deg >= 45.0 - 0.1, (p.name, m)
        assert m.gain_margin_db >= 8.0 - 0.05, (p.name, m)
        assert m.delay_margin_s >= 0.15 - 1e-3, (p.name, m)
        assert _score(m, SCHEDULE_TARGETS) >= 0.995
        # the reported margins are the budget's: recomputed independently, the same
        again = inner_margins(p, g, 0.1, 0.02, 0.08, 1.5)
        assert_allclose(again.phase_margin_deg, m.phase_margin_deg, rtol=1e-9)
        kps.append(g.kp)
    assert kps[1] < kps[0]
    fixed = inner_margins(plants[1], PidGains(kp=1.806, ki=1.736, kd=2.002,
                                               derivative_filter=0.05), 0.1, 0.02, 0.08, 1.5)
    assert not (fixed.stable and _score(fixed, SCHEDULE_TARGETS) >= 1.0), fixed
