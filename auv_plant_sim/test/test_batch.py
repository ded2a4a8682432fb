"""The batch path (auv_plant_sim.studies.batch) against run_scenario.

Families:
- exact: run_batch(exact=True) equals run_scenario to 1e-9 on every paper scenario and mode,
  with variants stepped together in one batch (other gains, lead, PID form, plant scale,
  sinusoid), so the variants do not leak into each other.
- table: the FuzzyTable is exact on its nodes and within 1e-4 of the engine between them;
  run_batch(exact=False), what the sensitivity study runs, gives the paper's metrics within a
  control period (times) and 0.2 % (errors) of run_scenario's.
- refusal: a case outside the batch form (observer on, actuator lag) or a wrong number of
  engine flags is refused with the reason.
- mixed: cases of several durations, engines and modes in one batch equal their own batches
  bit for bit (what the report's single batch of all its in-process runs relies on).
"""

from dataclasses import replace
import math

import numpy as np
import pytest

from auv_depth_control.lead import LeadConfig
from auv_depth_control.model import model_from_preset
from auv_depth_control.parameters.controller import paper_controller_config
from auv_plant_sim.studies.batch import batchable, Case, FuzzyTable, run_batch, series
from auv_plant_sim.studies.scenarios import (
    PAPER_SCENARIOS,
    run_scenario,
    scenario_metrics,
    with_duration,
)

MODEL = model_from_preset('table1')


def _variants(mode):
    cfg = paper_controller_config(mode=mode)
    text = replace(cfg, **{loop: replace(getattr(cfg, loop), derivative_on='error',
                                         anti_windup='clamp')
                           for loop in ('outer_pid', 'inner_pid')})
    other = replace(text, e_gain=1.3, de_gain=0.6, u_gain=5.0, lead=LeadConfig(2.0, 1.5, 0.2),
                    outer_pid=replace(cfg.outer_pid, anti_windup='none'))
    return [(cfg, MODEL), (text, MODEL.scaled(m_q=0.7)), (other, MODEL.scaled(u=1.3))]


@pytest.mark.parametrize('name', ['step_pos', 'sinusoid', 'disturbance'])
def test_exact_batch_equals_run_scenario(name):
    """Nine variants in one batch, each equal to its own run_scenario to 1e-9."""
    sc = with_duration(PAPER_SCENARIOS[name], 100.0 if name == 'disturbance' else 40.0)
    cases = [Case(sc, cfg, model) for mode in ('pid', 'fuzzy', 'fuzzy_lead')
             for cfg, model in _variants(mode)]
    out = run_batch(cases, exact=True)
    for i, c in enumerate(cases):
        s = run_scenario(c.scenario, c.config, c.model)
        for key in ('depth', 'depth_true', 'delta_s', 'pitch'):
            np.testing.assert_allclose(out[key][:, i], s[key], rtol=0, atol=1e-9,
                                       err_msg=f'{c.config.mode} case {i} {key}')


def test_other_sinusoids_in_one_batch():
    sc = PAPER_SCENARIOS['sinusoid']
    cfg = paper_controller_config(mode='fuzzy_lead')
    cases = [Case(with_duration(replace(sc, setpoint=replace(sc.setpoint, sine_amplitude=a,
                                                             sine_period=p)), 30.0), cfg, MODEL)
             for a, p in ((1.0, 30.0), (7.5, 90.0))]
    out = run_batch(cases)
    for i, c in enumerate(cases):
        s = run_scenario(c.scenario, c.config, c.model)
        np.testing.assert_allclose(out['depth'][:, i], s['depth'], atol=1e-9)
        np.testing.assert_allclose(out['depth_setpoint'][:, i], s['depth_setpoint'], atol=0)


def test_fuzzy_table_is_exact_on_nodes_and_close_between():
    cfg = paper_controller_config()
    tab = FuzzyTable(cfg.fuzzy_engine, step=0.05)
    g1 = tab.lo1 + tab.h1 * np.arange(tab.n1)
    g2 = tab.lo2 + tab.h2 * np.arange(tab.n2)
    x1, x2 = np.repeat(g1, len(g2)), np.tile(g2, len(g1))
    np.testing.assert_allclose(tab(x1, x2), cfg.fuzzy_engine.many(x1, x2), atol=1e-15)
    # Outside the universes: clipped like the engine.
    assert tab(np.array([9.0]), np.array([-9.0]))[0] == \
        pytest.approx(cfg.fuzzy_engine(9.0, -9.0), abs=1e-15)
    assert FuzzyTable(cfg.fuzzy_engine).max_error() < 1e-4


def test_table_batch_gives_the_paper_metrics():
    for name in ('step_pos', 'sinusoid', 'disturbance'):
        sc = PAPER_SCENARIOS[name]
        cases = [Case(sc, paper_controller_config(mode=m), MODEL)
                 for m in ('fuzzy', 'fuzzy_lead')]
        out = run_batch(cases, exact=False)
        for i, c in enumerate(cases):
            a = scenario_metrics(sc, series(out, i))
            b = scenario_metrics(sc, run_scenario(sc, c.config, MODEL))
            for k in ('settling_time', 'rise_time', 'recovery_time', 'phase_lag_s'):
                if k in b and math.isfinite(b[k]):
                    assert a[k] == pytest.approx(b[k], abs=0.021), (name, k)
            for k in ('rms_error', 'iae', 'disturbance_peak'):
                if k in b:
                    assert a[k] == pytest.approx(b[k], rel=2e-3), (name, k)


def test_cases_outside_the_batch_form_are_refused():
    sc = PAPER_SCENARIOS['step_pos']
    vehicle = replace(paper_controller_config(), speed_scheduling=True)
    assert not batchable(Case(sc, vehicle, MODEL))
    with pytest.raises(ValueError, match='not in the batch form'):
        run_batch([Case(sc, vehicle, MODEL)])
    with pytest.raises(ValueError, match='2 exact flags for 1 cases'):
        run_batch([Case(sc, paper_controller_config(), MODEL)], exact=[True, False])


def test_mixed_durations_and_engines_in_one_batch_equal_their_own_batches():
    """Cases of three durations, table and exact engine, PID and fuzzy, in one batch: each
    case's series is bit for bit the one of its own batch (its length included)."""
    cases, exact = [], []
    for name, dur in (('step_pos', 12.0), ('sinusoid', 30.0), ('disturbance', 21.0)):
        sc = with_duration(PAPER_SCENARIOS[name], dur)
        if name == 'disturbance':
            sc = replace(sc, disturbance=replace(sc.disturbance, output_depth_start=10.0))
        for mode in ('pid', 'fuzzy', 'fuzzy_lead'):
            for ex in (True, False):
                cases.append(Case(sc, paper_controller_config(mode=mode), MODEL))
                exact.append(ex)
    together = run_batch(cases, exact=exact)
    assert list(together['steps']) == [int(round(c.scenario.duration * 50)) + 1 for c in cases]
    for i, (c, ex) in enumerate(zip(cases, exact)):
        alone = series(run_batch([c], exact=ex), 0)
        mine = series(together, i)
        assert len(mine['t']) == int(round(c.scenario.duration * 50)) + 1
        for key in alone:
            assert np.array_equal(mine[key], alone[key]), (i, key)
    # the engine choice is per case: the table and the engine differ somewhere
    assert any(not np.array_equal(series(together, i)['delta_s'],
                                  series(together, i + 1)['delta_s'])
               for i in range(0, len(cases), 2) if cases[i].config.mode != 'pid')
