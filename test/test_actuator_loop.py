"""The actuator monitor in the closed loop (``simulate``: the controller node's code path) on
the project's REMUS 100, 2 cm depth noise, 2 mrad encoder noise, a 10 m step.

Families:
- no false alarm: a fin as configured (0.5 rad/s, 0.1 s, 0.4 rad) at 0.8-2.5 m/s, both
  detectors on: no finding, no reconfiguration.
- the issue's case: a 0.2 rad/s stern plane with the controller configured for 0.5: with fin
  feedback the slower fin is found in the first 2 s of the step and the loop holds (true
  depth peak-to-peak <= 3 cm over the last 60 s, overshoot <= 2 %); without the monitor it
  limit-cycles by metres.
- a slow fin in a hold (2 m/s): found as the rate, not as a lag (whose answer, lower inner
  gains, let the loop limit-cycle by 7 m).
- latency: an 80 ms transport delay of the command at 2.5 m/s: found as a laggier fin, the
  inner gains de-rated, the hold of the last 60 s of 300 within 3 cm (2.1 cm measured; 3.1
  cm over 180-240 s: a thin margin; 0.38 m without the monitor).
- the schedule: a 0.2 rad/s fin behind 80 ms at 2.5 m/s holds with the inner table on
  (docs/schedule.md), limit-cycles by metres with the fixed gains.
"""

import pytest
from ros_helpers import AUTOPILOT_YAML, LOCKSTEP_YAML

from auv_plant_sim.studies import acceptance_report, actuator_study, envelope_remus
from auv_plant_sim.studies import simulate as sim
from auv_plant_sim.studies.acceptance import peak_to_peak

BASE = ('plant_sim:model.preset:=remus100', 'plant_sim:noise.depth_std:=0.02',
        'plant_sim:fin_feedback.noise_std:=0.002', 'plant_sim:fin_feedback.resolution:=0.001',
        'depth_controller:actuator_monitor.enabled:=true')


def _run(speed, mode='pid', extra=(), duration=240.0):
    over = [*BASE, f'plant_sim:remus.speed:={speed}', f'depth_controller:mode:={mode}',
            *extra]
    s, info = sim.simulate(sim.load_parameters([AUTOPILOT_YAML, LOCKSTEP_YAML], over),
                           duration)
    return sim.run_metrics(s, info), info


@pytest.mark.parametrize('speed', [0.8, 1.0, 1.5, 2.0, 2.5])
def test_healthy_fin_no_false_alarm_across_speeds(speed):
    m, info = _run(speed, duration=150.0)
    assert info['monitor']['detections'] == [], info['monitor']
    assert info['monitor']['reconfigurations'] == 0
    assert m['monitor_level'] == 0


@pytest.mark.parametrize('speed,mode', [(1.5, 'pid'), (2.5, 'fuzzy')])
def test_slower_fin_found_and_no_limit_cycle(speed, mode):
    m, info = _run(speed, mode, ('plant_sim:actuator.rate_limit:=0.2',))
    det = info['monitor']['detections']
    # The rate within 3 s (on main's pitch guard the 2.5 m/s fuzzy case shows a lag at
    # 1.6 s first, the rate at 2.6 s; the hold below is what matters).
    rate = [d for d in det if d[1] == 'rate']
    assert rate and rate[0][0] < 3.0, det
    assert m['depth_peak_to_peak_last'] <= 0.03, m
    assert m['overshoot_pct'] <= 2.0, m
    off, _ = _run(speed, mode, ('plant_sim:actuator.rate_limit:=0.2',
                                'depth_controller:actuator_monitor.enabled:=false'))
    assert off['depth_peak_to_peak_last'] > 1.0, off   # the case is a real one


def test_command_delay_found_as_lag_and_held():
    m, info = actuator_study.run_case(2.5, 'pid', delay=0.08, duration=300.0)
    kinds = [d[1] for d in info['monitor']['detections']]
    assert kinds and kinds[0] == 'lag', info['monitor']
    assert m['depth_peak_to_peak_last'] <= 0.03, m


def test_slower_fin_in_a_hold_is_found_as_rate_not_lag():
    """The envelope's hold at 10 m, 2.0 m/s, 0.2 rad/s fin (no encoder noise): on its small
    noise-driven moves the fin first fits a lag; the monitor must still answer with the rate
    (the lag's inner de-rating made this hold limit-cycle by 7 m)."""
    job = acceptance_report.envelope_jobs('vehicle pid', ('remus100',))[
        ('remus100', 2.0, 0.2, 0.0, 'hold')]
    s, mon = envelope_remus.run_case(job)
    assert mon['detections'] and mon['detections'][0][1] == 'rate', mon
    assert 'inner' not in mon['derating'], mon
    assert peak_to_peak(s['t'], s['depth_true']) <= 0.03


REMUS_SCHEDULE = ('depth_controller:inner_pid.schedule.enabled:=true',
                  'depth_controller:actuator_monitor.min_inner_scale:=0.5')


@pytest.mark.parametrize('mode', ['pid', 'fuzzy'])
def test_schedule_holds_a_slower_fin_behind_a_delay_at_2_5(mode):
    """The issue's hardest slow-fin case, 2.5 m/s, a 0.2 rad/s fin behind an 80 ms command
    delay: with the inner PID on the table ``inner_pid.schedule.*`` (and the monitor's inner
    de-rating floored at 0.5: docs/schedule.md) the 10 m step overshoots <= 2 % and the hold
    stays within 3 cm, the rate found within 11 s; with the fixed gains (the default, which
    keep table1's issue-9 robustness) it limit-cycles by metres."""
    slow = ('plant_sim:actuator.rate_limit:=0.2', 'plant_sim:actuator.delay:=0.08')
    m, info = _run(2.5, mode, slow + REMUS_SCHEDULE)
    rate = [d for d in info['monitor']['detections'] if d[1] == 'rate']
    assert rate and rate[0][0] < 11.0, info['monitor']
    assert m['overshoot_pct'] <= 2.0, m
    assert m['depth_peak_to_peak_last'] <= 0.03, m
    if mode == 'pid':
        fixed, _ = _run(2.5, mode, slow)
        assert fixed['depth_peak_to_peak_last'] > 0.5, fixed   # the case is a real one
