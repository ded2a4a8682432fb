"""The issue-17 envelope study on table1 (``envelope_remus --presets table1``).

Families:
- the jobs: table1's grid is its 3 m/s times the forward-speed factors, each job carrying its
  factor (``model.scale.u``), the fin rate and the delay, on seeds of its own;
- the runs: the factor reaches the plant and the controller (the measured speed is U x
  factor, and a different factor gives a different step), and the table counts the criteria;
- the command line: an unknown plant is refused.
"""

import math

import numpy as np
import pytest

from auv_plant_sim.studies import acceptance_report as ar
from auv_plant_sim.studies import envelope_remus as er
from auv_plant_sim.studies.simulate import simulate


def _simulate(job):
    s, _ = simulate(er.job_values(job))
    return s


def test_table1_jobs_cover_the_speed_factors_fin_rates_and_delays():
    """One step and one hold per (factor, fin rate, delay), keyed by U = 3 m/s x factor,
    each with its factor, rate and delay in the plant's overrides and a seed of its own."""
    jobs = er.table1_jobs('vehicle pid')
    speeds = sorted({k[1] for k in jobs})
    assert speeds == pytest.approx([3.0 * f for f in er.TABLE1_SCALES])
    assert len(jobs) == (len(er.TABLE1_SCALES) * len(ar.ENVELOPE_FIN_RATES)
                         * len(ar.ENVELOPE_DELAYS) * 2)
    seeds = set()
    for (preset, u, rate, delay, case), (files, ov) in jobs.items():
        pl = ov['plant_sim']
        assert preset == 'table1' and pl['model.preset'] == 'table1'
        assert pl['model.scale.u'] * 3.0 == pytest.approx(u)
        assert pl['actuator.rate_limit'] == rate and pl['actuator.delay'] == delay
        assert case in ('step', 'hold')
        seeds.add(pl['noise.seed'])
    assert len(seeds) == len(jobs)


def test_the_speed_factor_reaches_the_plant_and_the_controller():
    """At factor 0.7 the plant reports 2.1 m/s (what the speed-scheduled loop uses), and the
    step differs from the one at factor 1.3 (the factor is not dropped on the way)."""
    jobs = er.table1_jobs('vehicle pid', scales=(0.7, 1.3))
    slow = _simulate(jobs[('table1', 2.1, 0.5, 0.0, 'step')])
    fast = _simulate(jobs[('table1', 3.9, 0.5, 0.0, 'step')])
    assert np.median(slow['speed_measured']) == pytest.approx(2.1, rel=1e-6)
    assert np.median(fast['speed_measured']) == pytest.approx(3.9, rel=1e-6)
    assert not np.allclose(slow['depth_true'], fast['depth_true'])


def test_the_table1_table_counts_its_criteria():
    """One table1 cell, step only: its row is in the markdown, with the overshoot and the
    actual pitch judged (2 criteria), and the counts name the plant."""
    text, (met, total) = er.run([], (0.5,), (0.0,), ['pid'], ['step'], presets=('table1',),
                                table1_scales=(1.0,), progress=None)
    assert total == 2 and 0 <= met <= 2
    assert '## vehicle pid, table1' in text
    row = [ln for ln in text.splitlines() if ln.startswith('| 3 | 0.5 | 0 |')]
    assert len(row) == 1
    over = float(row[0].split('|')[4].split()[0])
    assert math.isfinite(over) and over >= 0.0
    assert f'table1 pid: {met} of 2' in text


def test_an_unknown_plant_is_refused():
    with pytest.raises(SystemExit) as e:
        er.main(['--presets', 'nope'])
    assert e.value.code == 2
