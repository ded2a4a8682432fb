"""The acceptance report's runs are ``simulate`` runs, and the command it prints reproduces them.

Family "reproducible": the command line printed under each table, run through ``simulate``'s
own argument parsing, gives the same series bit for bit as the report's run of that case.
Family "criteria": the issue-13 rows flag a limit cycle and a slow step (synthetic series).
"""

import shlex

import numpy as np

from auv_plant_sim.studies import acceptance_report as ar
from auv_plant_sim.studies import simulate as sim


def test_printed_command_reproduces_the_run(tmp_path, monkeypatch, capsys):
    """``simulate <the printed arguments>`` writes exactly the report's delta_s and depth."""
    monkeypatch.chdir(ar.find_config('autopilot.yaml').rsplit('/config/', 1)[0])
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
