"""The inner pitch PID scheduled over forward speed (``inner_pid.schedule.*``).

Family "table": the gains at U are the linear interpolation of the table, clamped at its ends,
the same on floats and on arrays (np.interp's arithmetic).
Family "validation": a table that is not strictly increasing, of unequal lengths, with mixed
zero and non-zero ki or kd, or a zero kp, is refused naming the parameter.
Family "closed loop": at a constant speed the scheduled controller is the fixed-gain
controller with the interpolated gains; without speed scheduling the table is not used;
switching the table on mid-run does not bump delta_s; the batched study equals run_scenario
with a schedule on.
"""

from dataclasses import replace

import numpy as np
import pytest

from auv_depth_control.backend import ARRAY, SCALAR
from auv_depth_control.dual_loop import DualLoopController, GainSchedule
from auv_depth_control.exceptions import ConfigError
from auv_depth_control.model import model_from_preset
from auv_depth_control.parameters.controller import default_controller_config
from auv_plant_sim.simulator import DepthPlanePlant, NoiseConfig
from auv_plant_sim.studies import robustness as rs

DT = 0.02
TABLE = {'inner_pid.schedule.enabled': True,
         'inner_pid.schedule.speeds': [1.0, 2.0, 4.0],
         'inner_pid.schedule.kp': [4.0, 2.0, 1.0],
         'inner_pid.schedule.ki': [3.0, 2.0, 0.5],
         'inner_pid.schedule.kd': [5.0, 2.5, 1.5]}


def test_gains_are_interpolated_and_clamped_at_the_ends():
    s = GainSchedule((1.0, 2.0, 4.0), (4.0, 2.0, 1.0), (3.0, 2.0, 0.5), (5.0, 2.5, 1.5))
    assert s.gains_at(0.5, SCALAR) == (4.0, 3.0, 5.0)
    assert s.gains_at(9.0, SCALAR) == (1.0, 0.5, 1.5)
    assert s.gains_at(2.0, SCALAR) == pytest.approx((2.0, 2.0, 2.5), abs=1e-15)
    assert s.gains_at(3.0, SCALAR) == pytest.approx((1.5, 1.25, 2.0), abs=1e-15)
    u = np.linspace(0.2, 5.0, 97)
    batched = s.gains_at(u, ARRAY)
    for i, v in enumerate(u):
        np.testing.assert_allclose([b[i] for b in batched], s.gains_at(float(v), SCALAR),
                                   rtol=0, atol=1e-14)


@pytest.mark.parametrize('change, name', [
    ({'inner_pid.schedule.speeds': [1.0, 1.0, 4.0]}, 'inner_pid.schedule.speeds'),
    ({'inner_pid.schedule.speeds': [2.0, 1.0, 4.0]}, 'inner_pid.schedule.speeds'),
    ({'inner_pid.schedule.kp': [4.0, 2.0]}, 'inner_pid.schedule.kp'),
    ({'inner_pid.schedule.kd': [5.0, 2.5, 1.5, 1.0]}, 'inner_pid.schedule.kd'),
    ({'inner_pid.schedule.ki': [3.0, 0.0, 0.5]}, 'inner_pid.schedule.ki'),
    ({'inner_pid.schedule.kp': [4.0, 0.0, 1.0]}, 'inner_pid.schedule.kp'),
])
def test_a_bad_table_is_refused_naming_the_parameter(change, name):
    with pytest.raises(ConfigError, match=name.replace('.', r'\.')):
        default_controller_config(**dict(TABLE, **change))


def _run(cfg, speed, n=1500, switch=None):
    plant = DepthPlanePlant(replace(model_from_preset('table1'), a_z=-speed), DT,
                            noise=NoiseConfig(depth_std=0.02, pitch_std=0.001,
                                              pitch_rate_std=0.002, seed=3))
    ctrl = DualLoopController(cfg, DT)
    out = []
    for k in range(n):
        if switch is not None and k == switch[0]:
            ctrl.reconfigure(switch[1])
        m = plant.measure()
        d = ctrl.update(2.0, m.depth, m.pitch, pitch_rate=m.pitch_rate, speed=m.speed,
                        depth_rate=m.depth_rate)
        out.append(d)
        plant.step(d)
    return np.array(out)


@pytest.mark.parametrize('speed', [0.8, 1.5, 3.0, 5.0])
def test_at_a_constant_speed_the_schedule_is_the_interpolated_fixed_gains(speed):
    sched = default_controller_config(**TABLE)
    kp, ki, kd = sched.inner_schedule.gains_at(speed, SCALAR)
    fixed = default_controller_config(**{'inner_pid.kp': kp, 'inner_pid.ki': ki,
                                         'inner_pid.kd': kd})
    np.testing.assert_allclose(_run(sched, speed), _run(fixed, speed), rtol=0, atol=1e-12)
    # ... and not the unscheduled gains (the table does act).
    assert np.max(np.abs(_run(sched, speed) - _run(default_controller_config(), speed))) > 1e-4


def test_without_speed_scheduling_the_table_is_not_used():
    off = default_controller_config(**TABLE, speed_scheduling=False)
    assert not off.inner_scheduled
    np.testing.assert_array_equal(
        _run(off, 2.0, 500), _run(default_controller_config(speed_scheduling=False), 2.0, 500))


def test_switching_the_table_on_mid_run_is_bumpless():
    """20 s into a 2 m step at 1.0 m/s, no rate limit to hide a jump (the table's gains are
    2.2x the fixed kp there): the first command with the table equals the last without it
    (the PID re-bases its integral), and the loop then moves on from it."""
    base = default_controller_config(delta_rate_limit=0.0)
    k0 = 1000
    d = _run(base, 1.0, k0 + 100,
             switch=(k0, default_controller_config(delta_rate_limit=0.0, **TABLE)))
    assert abs(d[k0] - d[k0 - 1]) < 1e-12
    assert np.max(np.abs(d[k0 + 1:] - _run(base, 1.0, k0 + 100)[k0 + 1:])) > 1e-5


def test_batched_study_equals_run_scenario_with_a_schedule():
    """The schedule per case (each case its own speed) in the batched controller equals the
    scalar controller case by case."""
    base = rs.load_base(None, 20.0)
    base.cfg = default_controller_config(**TABLE)
    cases = rs.make_cases(4, seed=8)
    setups = [rs.case_setup(base, c) for c in cases]
    assert rs.vectorizable(base, setups, cases)
    _, _, _, true, delta = rs.run_vectorized(base, setups)
    for i, c in enumerate(cases):
        _, s = rs.run_scalar(base, c)
        np.testing.assert_allclose(delta[:, i], s['delta_s'], rtol=0, atol=1e-9)
        np.testing.assert_allclose(true[:, i], s['depth_true'], rtol=0, atol=1e-9)


@pytest.mark.parametrize('speed', [1.5, 2.5])
def test_the_monitors_inner_derating_acts_on_a_scheduled_table(speed):
    """The actuator monitor's answer to a laggier fin (inner gains x k) reaches a scheduled
    inner PID: a de-rated configuration runs as the table scaled by k by hand, and not as
    the table in force (before the fix the de-rating scaled only the unused fixed gains)."""
    from auv_depth_control.actuator_monitor import Derating
    sched = default_controller_config(**TABLE)
    k = 0.5
    derated = Derating(inner_scale=k).apply(sched)
    assert derated.inner_schedule.kp == tuple(v * k for v in sched.inner_schedule.kp)
    by_hand = default_controller_config(**dict(
        TABLE, **{f'inner_pid.schedule.{g}': [v * k for v in TABLE[f'inner_pid.schedule.{g}']]
                  for g in ('kp', 'ki', 'kd')}))
    got = _run(derated, speed, 600)
    np.testing.assert_allclose(got, _run(by_hand, speed, 600), rtol=0, atol=1e-12)
    assert np.max(np.abs(got - _run(sched, speed, 600))) > 1e-4
    # Mid-run, as the monitor applies it (reconfigure): bumpless, then the scaled gains.
    d = _run(sched, speed, 700, switch=(500, derated))
    assert abs(d[500] - d[499]) < 0.5 * 0.02 + 1e-12   # within the rate limit
    assert np.max(np.abs(d[501:] - _run(sched, speed, 700)[501:])) > 1e-5
