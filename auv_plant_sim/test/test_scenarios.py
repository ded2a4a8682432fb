"""Tests of the paper scenarios and the in-process closed-loop simulator (scenarios).

Families: runs (every paper scenario runs in every mode and returns finite series of the right
length), step (fuzzy_lead and pid hold the +10 m step; the -10 m step mirrors it), disturbance
(the output disturbance is seen and recovered from), ordering (the lockstep order: measure at
t_k, command, then hold over [t_k, t_k+1)), robustness (every coefficient case still settles),
options (plant sub-stepping, record=False, validation).
"""

import math

import numpy as np
from numpy.testing import assert_allclose
import pytest

from auv_depth_control.dual_loop import MODES
from auv_depth_control.exceptions import ConfigError
from auv_depth_control.model import model_from_preset
from auv_depth_control.parameters.controller import paper_controller_config
from auv_plant_sim.studies.scenarios import (
    EXTRA_SERIES,
    PAPER_SCENARIOS,
    ROBUSTNESS_CASES,
    run_scenario,
    Scenario,
    scenario_metrics,
    SERIES,
    with_duration,
)

MODEL = model_from_preset('table1')
RATE = 50.0


@pytest.fixture(scope='module')
def runs():
    """Lazily computed {(mode, scenario): (series, metrics)} shared by the tests below."""
    cache = {}

    def get(mode, name):
        if (mode, name) not in cache:
            sc = PAPER_SCENARIOS[name]
            s = run_scenario(sc, paper_controller_config(mode=mode), MODEL)
            cache[mode, name] = s, scenario_metrics(sc, s)
        return cache[mode, name]
    return get


# --- runs ------------------------------------------------------------------------------------

@pytest.mark.parametrize('name', sorted(PAPER_SCENARIOS))
@pytest.mark.parametrize('mode', MODES)
def test_every_paper_scenario_runs(runs, mode, name):
    """Each scenario gives every series, finite, with duration * rate + 1 samples, and the
    metrics that apply to its kind."""
    s, m = runs(mode, name)
    sc = PAPER_SCENARIOS[name]
    n = int(round(sc.duration * RATE)) + 1
    assert set(s) == set(SERIES) | set(EXTRA_SERIES)
    for key in SERIES:
        assert s[key].shape == (n,) and np.all(np.isfinite(s[key])), key
    assert_allclose(s['t'], np.arange(n) / RATE, rtol=0, atol=1e-9)
    assert s['depth_true'][0] == sc.initial_depth
    expected = {'iae', 'ise', 'itae', 'max_abs_delta_s', 'max_abs_delta_s_rate'}
    expected |= ({'rms_error', 'amplitude_ratio', 'phase_lag_rad', 'phase_lag_s'}
                 if sc.kind == 'sinusoid' else
                 {'rise_time', 'settling_time', 'overshoot_pct', 'steady_state_error'})
    if sc.kind == 'disturbance':
        expected |= {'disturbance_peak', 'recovery_time'}
    assert set(m) == expected
    assert m['max_abs_delta_s'] <= paper_controller_config().delta_limit


def test_run_of_120_s_has_the_right_length():
    """A 120 s run at 50 Hz gives 6001 samples from 0 to 120 s."""
    s = run_scenario(with_duration(PAPER_SCENARIOS['step_pos'], 120.0),
                     paper_controller_config(), MODEL)
    assert all(len(v) == 6001 for v in s.values())
    assert s['t'][-1] == pytest.approx(120.0)


# --- step ------------------------------------------------------------------------------------

@pytest.mark.parametrize('mode', ['fuzzy_lead', 'pid'])
def test_step_is_held(runs, mode):
    """fuzzy_lead and pid both hold the +10 m step: steady error < 0.05 m, finite settling."""
    _, m = runs(mode, 'step_pos')
    assert abs(m['steady_state_error']) < 0.05
    assert math.isfinite(m['settling_time']) and m['settling_time'] < 60.0
    assert math.isfinite(m['rise_time'])


@pytest.mark.parametrize('mode', MODES)
def test_negative_step_mirrors_the_positive_step(runs, mode):
    """The linear plant and the odd fuzzy map make 20 -> 10 m the mirror image of 0 -> 10 m."""
    pos, _ = runs(mode, 'step_pos')
    neg, _ = runs(mode, 'step_neg')
    assert_allclose(20.0 - neg['depth_true'], pos['depth_true'], rtol=0, atol=1e-9)
    assert_allclose(neg['delta_s'], -pos['delta_s'], rtol=0, atol=1e-9)


# --- disturbance -----------------------------------------------------------------------------

@pytest.mark.parametrize('mode', MODES)
def test_output_disturbance_is_recovered(runs, mode):
    """The +2 m output disturbance at 80 s shows as a 2 m measured error, and the measured depth
    comes back within 2 % of the disturbance of the setpoint."""
    s, m = runs(mode, 'disturbance')
    assert m['disturbance_peak'] == pytest.approx(2.0, abs=0.01)
    assert math.isfinite(m['recovery_time']) and m['recovery_time'] < 60.0
    # It is the measurement that is disturbed: the loop brings the measured depth back to 10 m
    # by raising the vehicle to a true depth of 8 m.
    after = s['t'] >= 100.0
    assert_allclose(s['depth'][after] - s['depth_true'][after], 2.0, rtol=0, atol=1e-12)
    assert s['depth_true'][-1] == pytest.approx(8.0, abs=0.05)


def test_sinusoid_is_tracked(runs):
    """All modes follow the 10 + 5 sin(2 pi t / 60) reference with gain near 1 and a lag."""
    for mode in MODES:
        _, m = runs(mode, 'sinusoid')
        assert 0.8 < m['amplitude_ratio'] < 1.1
        assert 0.0 <= m['phase_lag_s'] < 5.0
        assert m['rms_error'] < 1.5


# --- ordering --------------------------------------------------------------------------------

def test_lockstep_order(runs):
    """delta_s[k] is computed from the measurement at t_k and is held over [t_k, t_k+1): the
    actual stern plane at t_k is the command of step k - 1 (no actuator dynamics)."""
    s, _ = runs('fuzzy_lead', 'step_pos')
    assert s['delta_s_actual'][0] == 0.0
    assert_allclose(s['delta_s_actual'][1:], s['delta_s'][:-1], rtol=0, atol=0)


# --- robustness ------------------------------------------------------------------------------

@pytest.mark.parametrize('case', sorted(ROBUSTNESS_CASES))
def test_robustness_cases_still_hold_the_step(case):
    """With each coefficient scaled by 0.7 or 1.3, fuzzy_lead still settles on the +10 m step."""
    sc = PAPER_SCENARIOS['step_pos']
    s = run_scenario(sc, paper_controller_config(), MODEL.scaled(**ROBUSTNESS_CASES[case]))
    m = scenario_metrics(sc, s)
    assert abs(m['steady_state_error']) < 0.05
    assert math.isfinite(m['settling_time'])


# --- options ---------------------------------------------------------------------------------

def test_plant_substeps_match_the_exact_discretization():
    """A plant stepped twice per control period at 100 Hz gives the same run (ZOH is exact and
    the command is held over the control period), to rounding."""
    sc = with_duration(PAPER_SCENARIOS['step_pos'], 30.0)
    cfg = paper_controller_config()
    a = run_scenario(sc, cfg, MODEL)
    b = run_scenario(sc, cfg, MODEL, plant_rate=100.0)
    assert_allclose(b['depth_true'], a['depth_true'], rtol=0, atol=1e-8)


def test_bad_options_are_refused():
    """plant_rate not a multiple of the control rate, or a non-positive duration, is refused."""
    with pytest.raises(ConfigError, match='^plant_rate'):
        run_scenario(PAPER_SCENARIOS['step_pos'], paper_controller_config(), MODEL,
                     plant_rate=75.0)
    with pytest.raises(ConfigError, match='^scenario.duration'):
        Scenario('x', PAPER_SCENARIOS['step_pos'].setpoint, duration=0.0)


def test_record_false_returns_none():
    """record=False runs without recording and returns None."""
    sc = with_duration(PAPER_SCENARIOS['step_pos'], 1.0)
    assert run_scenario(sc, paper_controller_config(), MODEL, record=False) is None
