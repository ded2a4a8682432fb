"""identify and tune on the simulator's plants: the manoeuvre through simulate's injector hook
(what the ident_manoeuvre node does between controller and fin), then the command-line tools
on the CSVs (families: REMUS 100 heave-pitch recovery, table1 end to end)."""

import numpy as np
import pytest
import yaml

from auv_depth_control.autotune import main as tune_main
from auv_depth_control.exceptions import ConfigError
from auv_depth_control.identification import ExcitationInjector, Multisine
from auv_depth_control.identify import main as identify_main
from auv_depth_control.parameters.files import find_config
from auv_plant_sim.remus import linearize, RemusModel
from auv_plant_sim.studies.simulate import load_parameters, simulate, write_csv


def _record(path, overrides, seconds=170.0):
    ov = ['plant_sim:initial.depth:=10.0', 'setpoint:initial_depth:=10.0',
          'setpoint:step_depths:=[10.0]', 'plant_sim:noise.depth_std:=0.02',
          'plant_sim:sim.clock_mode:=sim',
          # The manoeuvre sits between controller and fin: the fin does not follow the
          # controller's command by design, which the actuator monitor would take for a fault.
          'depth_controller:actuator_monitor.enabled:=false'] + overrides
    values = load_parameters([find_config('autopilot.yaml')], ov)
    inj = ExcitationInjector(Multisine(amplitude=0.05, period=50.0, periods=3),
                             start_delay=10.0)
    series, _ = simulate(values, duration=seconds, injector=inj)
    assert inj.finished and not inj.abort_reason
    write_csv(path, series)


def test_identify_recovers_the_remus_pitch_row_at_1_5_m_s(tmp_path):
    """The pitch row of the REMUS 100's linearization (heave-pitch states w, q, theta, with
    the cross-flow drag w|w|, q|q| fitted beside it) within 5 % (the issue asks 10 %)."""
    csv = tmp_path / 'remus_1.5.csv'
    _record(str(csv), ['plant_sim:model.preset:=remus100', 'plant_sim:remus.speed:=1.5'])
    assert identify_main([str(csv), '--out', str(tmp_path / 'id'), '--skip', '10']) == 0
    fam = yaml.safe_load((tmp_path / 'id' / 'family.yaml').read_text())['family']
    e = fam[0]
    assert e['structure'] == 'heave_pitch' and e['speed'] == pytest.approx(1.5)
    lin = linearize(RemusModel(), 1.5)
    truth = {'M_w': lin.a4[1, 0], 'M_q': lin.a4[1, 1], 'M_theta': lin.a4[1, 3],
             'M_delta_s': lin.b4[1, 0]}
    for name, v in truth.items():
        got, ci, _ = e['coefficients'][name]
        assert got == pytest.approx(v, rel=0.05), name
    assert e['vaf_held_out']['pitch'] > 95.0
    plant = yaml.safe_load((tmp_path / 'id' / 'plant_1.50.yaml').read_text())
    assert plant['plant_sim']['ros__parameters']['model.source'] == 'heave_pitch'


def test_identify_then_tune_on_table1_writes_an_overlay_with_the_margins(tmp_path):
    csv = tmp_path / 'table1.csv'
    _record(str(csv), ['plant_sim:model.preset:=table1'])
    assert identify_main([str(csv), '--out', str(tmp_path / 'id'), '--skip', '10']) == 0
    out = tmp_path / 'overlay.yaml'
    assert tune_main([str(tmp_path / 'id' / 'family.yaml'), '--out', str(out)]) == 0
    p = yaml.safe_load(out.read_text())['depth_controller']['ros__parameters']
    assert p['mode'] == 'pid' and p['feedforward.speed'] == pytest.approx(3.0)
    assert all(np.isfinite([p['inner_pid.kp'], p['inner_pid.ki'], p['outer_pid.kp']]))
    # The designed table is switched on (the shipped file has the schedule off: a table
    # without it would leave the controller on the fixed inner gains at every speed).
    assert p['inner_pid.schedule.enabled'] is True
    assert p['inner_pid.schedule.speeds'] == [pytest.approx(3.0)]
    assert '| met |' in out.read_text()
    # The issue-9 rows the design aims at, on the true table1 with 2 cm depth noise: the
    # 1 m step (overshoot <= 2 %; the ki-only design overshot 7.7 %) and the hold's fin
    # rate (RMS <= 0.1 rad/s; 0.11-0.15 before the hold check lowered the inner gains).
    # Seeds other than tune's own (tune holds with seed 6 on the identified model).
    base = ['plant_sim:model.preset:=table1', 'plant_sim:noise.depth_std:=0.02',
            'plant_sim:sim.clock_mode:=sim', 'plant_sim:noise.seed:=12',
            'setpoint:initial_depth:=10.0', 'plant_sim:initial.depth:=10.0']
    ov = [f'depth_controller:{k}:={v}' for k, v in p.items()]
    series, _ = simulate(load_parameters([find_config('autopilot.yaml')], base + ov + [
        'setpoint:step_depths:=[10.0, 11.0]', 'setpoint:step_times:=[0.0, 5.0]']),
        duration=60.0)
    assert 100.0 * (series['depth_true'].max() - 11.0) / 1.0 <= 2.0
    series, _ = simulate(load_parameters([find_config('autopilot.yaml')], base + ov + [
        'setpoint:step_depths:=[10.0]']), duration=100.0)
    t, fin = series['t'], series['delta_s']
    m = t >= t[-1] - 60.0
    rate = np.diff(fin[m]) / np.diff(t[m])
    assert np.sqrt(np.mean(rate ** 2)) <= 0.1


def test_identify_refuses_a_run_that_is_not_data(tmp_path, capsys):
    bad = tmp_path / 'x.csv'
    bad.write_text('a,b\n1,2\n')
    assert identify_main([str(bad), '--out', str(tmp_path / 'o')]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'not a simulate CSV' in err[0]


def test_tune_holds_the_nonlinear_remus_at_1_5_m_s(tmp_path):
    """The family identify wrote for the REMUS 100 at 1.5 m/s (test/data): tune's overlay
    (its nonlinear step check met: the table says so) holds the true nonlinear REMUS (10 m
    step, 2 cm noise): overshoot <= 2 %, hold p2p <= 3 cm. (The inner PID that maximized
    ki alone limit-cycled there until the check raised its gains x 2; the integral zero
    bounded below the crossover holds as designed.)"""
    from pathlib import Path
    fam_path = Path(__file__).parent / 'data' / 'remus_family_1.5.yaml'
    out = tmp_path / 'overlay.yaml'
    # issue13: the REMUS table's criteria (the 10 m step; no 1 m step, no heave target).
    tune_main([str(fam_path), '--out', str(out), '--criteria', 'issue13'])
    text = out.read_text()
    row = [r for r in text.splitlines() if r.startswith('#   | 1.5 | ') and r.count('|') > 14]
    assert row and '| met |' in row[-1], text[:3000]
    # The margins of the loop the vehicle closes (both loops, the full fit) at those gains.
    assert '| yes |' in row[-1].split('| met |')[0], row[-1]
    p = yaml.safe_load(text)['depth_controller']['ros__parameters']
    ov = ['plant_sim:noise.depth_std:=0.02', 'plant_sim:sim.clock_mode:=sim',
          'plant_sim:model.preset:=remus100', 'plant_sim:remus.speed:=1.5',
          'setpoint:initial_depth:=5.0', 'plant_sim:initial.depth:=5.0',
          'setpoint:step_depths:=[5.0, 15.0]', 'setpoint:step_times:=[0.0, 10.0]']
    ov += [f'depth_controller:{k}:={v}' for k, v in p.items()]
    series, _ = simulate(load_parameters([find_config('autopilot.yaml')], ov), duration=130.0)
    t, z = series['t'], series['depth_true']
    assert 100.0 * (z.max() - 15.0) / 10.0 <= 2.0
    hold = z[t > 90.0]
    assert hold.max() - hold.min() <= 0.03


def _step10(files, extra=(), seconds=130.0):
    ov = ['plant_sim:noise.depth_std:=0.02', 'plant_sim:sim.clock_mode:=sim',
          'setpoint:initial_depth:=5.0', 'plant_sim:initial.depth:=5.0',
          'setpoint:step_depths:=[5.0, 15.0]', 'setpoint:step_times:=[0.0, 10.0]'] + list(extra)
    series, _ = simulate(load_parameters([find_config('autopilot.yaml')] + files, ov),
                         duration=seconds)
    t, z = series['t'], series['depth_true']
    hold = z[t > 90.0]
    return 100.0 * (z.max() - 15.0) / 10.0, hold.max() - hold.min()


def test_the_identified_heave_pitch_plant_file_runs_like_the_vehicle():
    """identify's plant file of a heave-pitch fit (model.source: heave_pitch, with the
    cross-flow drag) is a plant the loop can be verified on: the shipped controller holds a
    10 m step on it as on the true REMUS at 1.5 m/s (0.15 % / 1.5 cm there), and the
    residualized 3-state form, which it replaces, diverged."""
    from pathlib import Path
    plant = str(Path(__file__).parent / 'data' / 'remus_plant_1.50.yaml')
    over, p2p = _step10([plant])
    assert over <= 2.0 and p2p <= 0.03
    ident = yaml.safe_load(Path(plant).read_text())['plant_sim']['ros__parameters']
    true = _step10([], ['plant_sim:model.preset:=remus100', 'plant_sim:remus.speed:=1.5'])
    assert ident['model.source'] == 'heave_pitch'
    assert abs(over - true[0]) < 0.5 and abs(p2p - true[1]) < 0.01


@pytest.mark.parametrize('name, value, reason', [
    ('model.heave_pitch.A', '[1.0, 2.0]', 'A needs 9 values'),
    ('model.heave_pitch.drag', '[0.0, 0.0, .nan, 0.0]', 'must be finite'),
    ('model.heave_pitch.depth_row', '[1.0]', 'depth_row 2'),
])
def test_a_bad_heave_pitch_plant_is_refused_with_one_line(name, value, reason):
    from auv_depth_control.exceptions import ConfigError
    from auv_plant_sim.params import plant_from_params
    with pytest.raises(ConfigError, match=reason) as e:
        values = load_parameters([find_config('autopilot.yaml')],
                                 ['plant_sim:model.source:=heave_pitch',
                                  f'plant_sim:{name}:={value}'])
        plant_from_params(dict(values['plant_sim']))
    assert '\n' not in str(e.value) and 'heave_pitch' in str(e.value)


def test_tune_s_check_steps_1_m_and_runs_the_heave_of_acceptance():
    """step_check on table1's fit with the shipped-from-design overlay: the 1 m step and the
    0.1 m/s heave run (acceptance's issue-9 cases; the 10 m step alone let a weak-fin
    vehicle overshoot 1 m by 4.8 %), the heave peak within acceptance's order (0.185 m on
    the true table1); a heave twice as fast deviates further; issue13 runs neither."""
    from auv_depth_control import autotune as at
    from auv_depth_control.model import model_from_preset
    from auv_depth_control.parameters.controller import CONTROLLER_PARAMS
    m = model_from_preset('table1')
    pt = at.LinearPoint.from_model(-m.coefficients[3], m)
    res = at.tune_family([(pt, m, 0.0)])
    values, _ = at.overlay(res, {s.name for s in CONTROLLER_PARAMS})
    ck = at.step_check(pt, values, res.actuator, noise=0.0)
    assert 0.0 <= ck.overshoot_1m <= 2.0 and ck.met(at.Criteria())
    assert 0.1 <= ck.heave_peak <= 0.25, ck
    fast = at._identified_run(pt, values, res.actuator, 0.0, 80.0, 0.0, 9, disturbance={
        'disturbance.heave_rate': 0.2, 'disturbance.heave_rate_start': 20.0})
    z = np.asarray(fast[1])
    assert np.max(np.abs(z - z[0])) > 1.5 * ck.heave_peak
    only = at.step_check(pt, values, res.actuator, noise=0.0,
                         criteria=at.Criteria.named('issue13'))
    assert np.isnan(only.overshoot_1m) and np.isnan(only.heave_peak)
    with pytest.raises(ConfigError, match='disturbance'):
        at._identified_run(pt, values, res.actuator, 0.0, 10.0, 0.0, 9,
                           disturbance={'noise.depth_std': 1.0})


# A weak-fin vehicle (the default heave-pitch fit at 1.5 m/s with the fin x 0.5 and the pitch
# inertia x 1.5), at 1.0 m/s: the shipped gains cannot hold it for the manoeuvre (aborted 10 s
# in on the pitch bound, also at 0.02 rad). Its plant at 1.0 m/s and identify's fit of it at
# 2.0 m/s, where the shipped gains hold it.
WEAK_1_0 = ['plant_sim:model.source:=heave_pitch', 'plant_sim:model.heave_pitch.speed:=1.0',
            'plant_sim:model.heave_pitch.A:=[-0.51907, 0.392, 0.0204, 1.968, -0.21347, '
            '-0.46787, 0.0, 1.0, 0.0]',
            'plant_sim:model.heave_pitch.B:=[-0.062711, -0.23511, 0.0]',
            'plant_sim:model.heave_pitch.drag:=[-2.134, 0.6649, 3.9587, -15.427]',
            'plant_sim:model.heave_pitch.depth_row:=[1.0, -1.0]']
WEAK_FIT_2_0 = dict(
    a=[[-1.0797, 0.794, 0.0299], [3.949, -0.42297, -0.47435], [0.0, 1.0, 0.0]],
    b=[-0.25015, -0.9347, 0.0], depth_row=[1.0, 0.0, -1.9989])


def test_a_first_controller_scaled_from_another_speed_lets_a_weak_fin_vehicle_be_identified(
        tmp_path):
    """tune --extrapolate's path for a vehicle the shipped gains cannot hold: the 2.0 m/s
    fit scaled to 1.0 m/s (U, U^2), designed on, holds the true vehicle through the whole
    manoeuvre (the injector finishes without an abort), and identify (structure auto) fits
    the heave-pitch form from that run within 5 % on the pitch row (the pitch-only fit had
    folded the Munk moment into M_q > 0 at a held-out VAF of 99.7 %)."""
    from auv_depth_control import autotune as at
    from auv_depth_control.parameters.controller import CONTROLLER_PARAMS
    fit = at.LinearPoint(2.0, np.array(WEAK_FIT_2_0['a']), np.array(WEAK_FIT_2_0['b']),
                         np.array(WEAK_FIT_2_0['depth_row']))
    fam = at.extrapolate([(fit, fit.model(), 0.05)], [1.0])
    res = at.tune_family([f for f in fam if f[0].speed == 1.0])
    values, _ = at.overlay(res, {s.name for s in CONTROLLER_PARAMS})
    csv = tmp_path / 'weak_1.0.csv'
    _record(str(csv), WEAK_1_0 + [f'depth_controller:{k}:={v}' for k, v in values.items()])
    assert identify_main([str(csv), '--out', str(tmp_path / 'id'), '--skip', '10']) == 0
    e = yaml.safe_load((tmp_path / 'id' / 'family.yaml').read_text())['family'][0]
    assert e['structure'] == 'heave_pitch'
    for name, v in {'M_w': 1.968, 'M_q': -0.21347, 'M_theta': -0.46787,
                    'M_delta_s': -0.23511}.items():
        assert e['coefficients'][name][0] == pytest.approx(v, rel=0.05), name


def test_tune_limits_the_fin_to_a_stated_stall_angle(tmp_path, capsys):
    """tune --stall-angle: the overlay's delta_limit is the stall angle (below --limit), the
    design's held pitch follows the smaller fin, and the note says why; a stall angle out of
    range is refused with one line naming the option."""
    from pathlib import Path
    fam_path = Path(__file__).parent / 'data' / 'remus_family_1.5.yaml'
    out = tmp_path / 'stall.yaml'
    tune_main([str(fam_path), '--out', str(out), '--criteria', 'issue13',
               '--stall-angle', '0.2'])
    text = out.read_text()
    p = yaml.safe_load(text)['depth_controller']['ros__parameters']
    assert p['delta_limit'] == pytest.approx(0.2)
    free = tmp_path / 'free.yaml'
    capsys.readouterr()
    tune_main([str(fam_path), '--out', str(free), '--criteria', 'issue13'])
    # The healthy REMUS at 1.5 m/s: the fin holds it (no fin-authority WARN) with either fin.
    assert 'cannot hold the vehicle' not in capsys.readouterr().err
    assert 'NO: MISSED' not in out.read_text() + free.read_text()
    q = yaml.safe_load(free.read_text())['depth_controller']['ros__parameters']
    assert q['delta_limit'] == pytest.approx(0.4)
    # The held pitch is the fin's DC authority x the usable angle (capped at 1.2 rad).
    from auv_depth_control.autotune import load_family
    pt = load_family(str(fam_path))[0][0][0]
    k_dc = abs(pt.pitch_plant().response(np.array([1e-9j]))[0])
    for v, lim in ((p, 0.2), (q, 0.4)):
        assert v['reference.hold_pitch.pitch'][0] == pytest.approx(min(1.2, k_dc * lim),
                                                                   abs=1e-3)
    assert 'stall angle 0.2 rad' in text
    capsys.readouterr()
    with pytest.raises(SystemExit):
        tune_main([str(fam_path), '--out', str(out), '--stall-angle', '-1'])
    err = capsys.readouterr().err.strip().splitlines()
    assert '--stall-angle' in err[-1]


def test_the_fin_authority_check_flags_a_stalling_fin_against_the_fitted_trim():
    """fin_authority on identify's fits: the REMUS variant whose fin stalls at 0.1745 rad
    (with a 1 N m nose-up trim and 2 N of buoyancy) cannot leave the surface at 1.0 m/s:
    statically the fitted trim c_q (0.130 rad/s^2) needs 0.184 rad of fin, and on the fit
    started at the surface the nose runs up (acceptance: it stays at the surface, nose up).
    With a 0.25 rad fin the static balance holds, but the surface start still fails, as the
    true vehicle did with its fin at 0.25 rad; with 0.4 rad it dives (the true vehicle too).
    The same vehicle at 1.5 m/s (U^2) and the healthy REMUS at 1.5 m/s are held."""
    from pathlib import Path

    from auv_depth_control.autotune import Actuator, fin_authority, load_family
    data = Path(__file__).parent / 'data'

    def check(pt, usable):
        return fin_authority(pt, usable, 0.31, Actuator(limit=usable))
    stall = load_family(str(data / 'remusB_family_1.0.yaml'))[0][0][0]
    a = check(stall, 0.1745)
    assert not a.ok and a.departs is False and a.case.startswith('leaving the surface')
    assert a.trim == pytest.approx(0.130, abs=0.005)
    assert a.needed == pytest.approx(0.184, abs=0.005)
    assert a.fin_moment < a.moment
    b = check(stall, 0.25)
    assert b.needed < b.usable and b.departs is False and not b.ok
    assert check(stall, 0.4).ok
    assert check(stall.at_speed(1.5), 0.1745).ok
    healthy = load_family(str(data / 'remus_family_1.5.yaml'))[0][0][0]
    for usable in (0.1745, 0.4):
        h = check(healthy, usable)
        assert h.ok and h.departs and 'dive' in h.case, h


def test_tune_warns_and_exits_1_where_the_fin_cannot_hold_the_vehicle(tmp_path, capsys):
    """tune on the stalling REMUS variant's fit at 1.0 m/s with --stall-angle 0.1745: the
    fin-authority table says NO there, a WARN line names the speed and the case, and the
    exit status is 1."""
    from pathlib import Path
    fam_path = Path(__file__).parent / 'data' / 'remusB_family_1.0.yaml'
    out = tmp_path / 'stall.yaml'
    capsys.readouterr()
    rc = tune_main([str(fam_path), '--out', str(out), '--criteria', 'issue13',
                    '--stall-angle', '0.1745'])
    err = capsys.readouterr().err
    assert rc == 1
    warn = [r for r in err.splitlines() if r.startswith('tune: WARN: at 1 m/s')]
    assert any('cannot hold the vehicle' in r and 'surface' in r for r in warn), err
    assert any('cannot take the vehicle down from the surface' in r for r in warn), err
    row = [r for r in out.read_text().splitlines() if 'leaving the surface' in r]
    assert row and 'NO: MISSED' in row[0]
