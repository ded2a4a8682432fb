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
