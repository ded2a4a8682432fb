"""The acceptance report's runs are ``simulate`` runs, and the command it prints reproduces them.

Family "reproducible": the command line printed under each table, run through ``simulate``'s
own argument parsing, gives the same series bit for bit as the report's run of that case.
Family "criteria": the issue-13 rows flag a limit cycle and a slow step (synthetic series).
"""

import os
import shlex

import numpy as np
import pytest

from auv_depth_control import cli
from auv_depth_control.exceptions import ConfigError
from auv_plant_sim.studies import acceptance_report as ar
from auv_plant_sim.studies import simulate as sim


def test_printed_command_reproduces_the_run(tmp_path, monkeypatch, capsys):
    """``simulate <the printed arguments>`` writes exactly the report's delta_s and depth."""
    # The printed command is for a checkout (its config/ links to both packages' files).
    monkeypatch.chdir(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    job = ar.issue13_jobs('vehicle pid', seed=3)['step10@1.5']
    files, ov = job
    ov['plant_sim']['sim.duration'] = 20.0
    ours = ar.run_job((files, ov))
    argv = shlex.split(ar.command((files, ov)))[1:]
    argv[argv.index('--out') + 1] = str(tmp_path / 'run.csv')
    assert sim.main(argv) == 0
    capsys.readouterr()
    rows = np.genfromtxt(tmp_path / 'run.csv', delimiter=',', names=True)
    np.testing.assert_array_equal(rows['delta_s'], ours['delta_s'])
    np.testing.assert_array_equal(rows['depth_true'], ours['depth_true'])


def _series(z, t_end=240.0):
    t = np.arange(0.0, t_end + 1e-9, 0.02)
    return {'t': t, 'depth_true': z(t), 'depth_setpoint': np.full_like(t, 10.0),
            'delta_s': np.zeros_like(t)}


def test_issue13_rows_flag_limit_cycle_and_slow_step():
    """A 10 cm oscillation while holding fails the limit-cycle column; a step reaching the
    band at 45 s fails settling; a clean hold and heave pass."""
    runs = {}
    for u in ar.SPEEDS:
        runs[f'step10@{u}'] = _series(lambda t: np.minimum(t / 45.0, 1.0) * 10.0, 120.0)
        runs[f'hold@{u}'] = _series(lambda t: 10.0 + 0.05 * np.sin(t), 180.0)
        runs[f'heave@{u}'] = _series(lambda t: np.full_like(t, 10.0))
    runs['speed_step'] = _series(lambda t: 10.0 + 0.1 * (t > 60.0), 180.0)
    rows, step = ar.issue13_rows(runs)
    overshoot, settling, hold, heave = rows[1.0][:4]
    assert overshoot[2] and heave[2]
    assert not settling[2] and 44.0 < settling[0] < 45.0
    assert not hold[2] and abs(hold[0] - 0.1) < 1e-3
    assert step[2] and abs(step[0] - 0.1) < 1e-12


# --- issue 17: across the envelope -----------------------------------------------------------

def test_uncontrolled_wave_reference_is_the_integral_of_the_wave():
    """The wave criterion's reference (stern plane held at 0) on the REMUS: the depth moves
    as the integral of A sin(2 pi t / T), peak-to-peak A T / pi (a uniform heave current, no
    pitch arises)."""
    files, ov = ar.envelope_jobs('vehicle pid', presets=('remus100',))[
        ('remus100', 1.5, 0.5, 0.0, 'wave8')]
    values = ar._base_values(files)['plant_sim'] | ov['plant_sim']
    values['noise.depth_std'] = 0.02   # sensor noise does not move the true depth
    assert abs(ar.uncontrolled_p2p(values) - 0.1 * 8.0 / np.pi) < 1e-6


def test_envelope_jobs_cover_every_case_once():
    """Per REMUS speed: 2 fin rates x 2 delays x (step, hold) + 3 wave periods; table1 the
    same at its own speed; the overrides reach the plant (rate, delay, wave, speed)."""
    jobs = ar.envelope_jobs('vehicle fuzzy')
    assert len(jobs) == (5 + 1) * (2 * 2 * 2 + 3)
    _, ov = jobs[('remus100', 2.5, 0.2, 0.08, 'hold')]
    p = ov['plant_sim']
    assert (p['actuator.rate_limit'], p['actuator.delay'], p['remus.speed']) == (0.2, 0.08, 2.5)
    assert ov['depth_controller']['mode'] == 'fuzzy'
    _, ov = jobs[('table1', 3.0, 0.5, 0.0, 'wave15')]
    assert (ov['plant_sim']['disturbance.wave_amplitude'],
            ov['plant_sim']['disturbance.wave_period']) == (0.1, 15.0)


def test_envelope_rows_flag_each_criterion():
    """Synthetic runs: a 5 % overshoot, a 10 cm hold oscillation, a chattering fin (RMS rate
    above 0.1 rad/s), a pitch beyond the limit + 2 deg and a wave ratio above 1 all fail; the
    clean ones pass."""
    t = np.arange(0.0, 180.0 + 1e-9, 0.02)
    step = {'t': t, 'depth_true': np.minimum(t / 10.0, 1.0) * 10.5, 'delta_s': 0 * t,
            'pitch_true': np.full_like(t, 0.2)}
    hold = {'t': t, 'depth_true': 10.0 + 0.05 * np.sin(t), 'delta_s': 0.01 * (-1.0) ** np.arange(
        len(t)), 'pitch_true': np.full_like(t, 0.40)}
    wave = {'t': t, 'depth_true': 10.0 + 0.2 * np.sin(t), 'delta_s': 0 * t,
            'pitch_true': 0 * t, 'uncontrolled_p2p': 0.3}
    rows, waves = ar.envelope_rows({('remus100', 1.0, 0.5, 0.0, 'step'): step,
                                    ('remus100', 1.0, 0.5, 0.0, 'hold'): hold,
                                    ('remus100', 1.0, 0.5, 0.0, 'wave8'): wave}, 0.31)
    r = rows[('remus100', 1.0, 0.5, 0.0)]
    assert not r['overshoot, %'][1] and abs(r['overshoot, %'][0] - 5.0) < 1e-9
    assert not r['hold p2p, m'][1] and not r['hold RMS rate, rad/s'][1]
    assert not r['max pitch, deg'][1]   # 0.40 rad = 22.9 deg > 17.8 + 2
    ratio, ok = waves[('remus100', 1.0, 8.0)][:2]
    assert abs(ratio - 0.4 / 0.3) < 1e-3 and not ok


def test_an_overlay_file_goes_on_the_vehicle_controllers_before_the_p_overrides(tmp_path):
    """acceptance --params-file (e.g. the overlay `tune` wrote): its depth_controller block,
    then -p; a bad file is refused with one line naming it and the parameter."""
    ov = tmp_path / 'tuned.yaml'
    ov.write_text('depth_controller:\n  ros__parameters:\n    outer_pid.kp: 0.2\n'
                  '    inner_pid.schedule.enabled: true\nplant_sim:\n  ros__parameters:\n'
                  '    noise.depth_std: 0.5\n')
    got = ar.vehicle_overrides([str(ov)], [cli.override('depth_controller:outer_pid.kp:=0.3')])
    assert got == {'outer_pid.kp': 0.3, 'inner_pid.schedule.enabled': True}
    assert ar.vehicle_overrides([str(ov)]) == {'outer_pid.kp': 0.2,
                                               'inner_pid.schedule.enabled': True}
    bad = tmp_path / 'bad.yaml'
    bad.write_text('depth_controller:\n  ros__parameters:\n    outer_pid.kp: -1.0\n')
    with pytest.raises(ConfigError, match='bad.yaml: outer_pid.kp'):
        ar.vehicle_overrides([str(bad)])


def test_a_plant_file_puts_a_vehicle_of_your_own_under_every_case(tmp_path):
    """acceptance --plant-params-file: its plant_sim block goes on every job's plant, under the
    case's own overrides (the stated fin, noise, speed, robustness scale win), and the run is
    on that plant; a bad file is refused with one line naming it and the parameter."""
    veh = tmp_path / 'vehicle.yaml'
    veh.write_text('plant_sim:\n  ros__parameters:\n    model.source: coefficients\n'
                   '    model.M_delta_s: -10.38\n    model.U: 1.5\n    actuator.limit: 0.2\n'
                   '    noise.depth_std: 0.5\n')
    plant = ar.plant_overrides([str(veh)])
    assert plant['model.M_delta_s'] == -10.38 and plant['model.source'] == 'coefficients'
    ar._PLANT_OVERRIDES.update(plant)
    try:
        jobs = ar.issue9_jobs('vehicle pid', 'table1', seed=1)
    finally:
        ar._PLANT_OVERRIDES.clear()
    for _, ov in jobs.values():
        pl = ov['plant_sim']
        assert pl['model.source'] == 'coefficients' and pl['model.U'] == 1.5
        assert pl['actuator.limit'] == 0.4 and pl['noise.depth_std'] == 0.02
    assert jobs['robust_step:m_delta_sx0.7'][1]['plant_sim']['model.scale.m_delta_s'] == 0.7
    assert 'model.source' not in ar.issue9_jobs('vehicle pid', 'table1')['step10'][1][
        'plant_sim']
    runs = []
    for files, ov in (jobs['step1'], ar.issue9_jobs('vehicle pid', 'table1')['step1']):
        ov['plant_sim']['sim.duration'] = 5.0
        runs.append(ar.run_job((files, ov)))
    ours, base = runs
    assert not np.array_equal(ours['depth_true'], base['depth_true'])
    bad = tmp_path / 'bad.yaml'
    bad.write_text('plant_sim:\n  ros__parameters:\n    model.U: -1.0\n')
    with pytest.raises(ConfigError, match='bad.yaml: model.U'):
        ar.plant_overrides([str(bad)])
