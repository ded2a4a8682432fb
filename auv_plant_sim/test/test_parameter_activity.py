"""Every controller parameter either changes the law's output or is reported inactive.

Family "perturbation": in the vehicle configuration (pid and fuzzy_lead) and the paper's
(fuzzy_lead), each parameter of the depth_controller schema is perturbed alone in a 30 s
closed-loop probe (``studies.param_activity``); a parameter classified ``active`` must change
the run, one classified ``inactive``, ``name`` or ``check`` must leave it bit-identical (or be
refused). ``conditional`` parameters (events, part of the envelope) are pinned by name, so a
new parameter cannot hide there; ``supervision`` ones are the node's checks (their own tests).
Family "the node warns": ``inactive_parameters`` of the shipped configurations names what
the node warns about, with a reason.
"""

import pytest

from auv_depth_control.parameters.activity import inactive_parameters, parameter_activity
from auv_depth_control.parameters.controller import CONTROLLER_PARAMS
from auv_plant_sim.studies import param_activity as pa

EXPECT = {'active': ('changed',), 'inactive': ('same', 'refused'), 'name': ('same', 'refused'),
          'check': ('same', 'refused')}
CONDITIONAL = {'bumpless_time', 'min_speed', 'outer_pid.anti_windup', 'outer_pid.tracking_time',
               'inner_pid.tracking_time', 'reference.max_rate', 'fuzzy.integral_limit',
               # the pitch envelope: only while the predicted pitch passes pitch_limit, and
               # where the holdable pitch at U is below pitch_limit
               'pitch_guard.time', 'pitch_guard.gain', 'pitch_guard.brake',
               'reference.hold_pitch.enabled',
               'reference.hold_pitch.speeds', 'reference.hold_pitch.pitch',
               # the observer's depth noise over speed: only below depth_noise_speed
               'observer.depth_noise_speed', 'observer.depth_noise_exponent'}


@pytest.mark.parametrize('label', ['vehicle pid', 'vehicle fuzzy_lead', 'paper fuzzy_lead'])
def test_each_parameter_changes_the_run_or_is_reported_inactive(label):
    p = pa.configuration(label)
    act = parameter_activity(p)
    assert set(act) == {s.name for s in CONTROLLER_PARAMS}
    seen = pa.verdicts(p)
    wrong = []
    for name, (cat, why) in act.items():
        if cat == 'conditional':
            assert name in CONDITIONAL, name
            assert why, name
        elif cat == 'supervision':
            assert seen[name] == 'skipped', name
        elif seen[name] not in EXPECT[cat]:
            wrong.append((name, cat, seen[name], why))
        if cat == 'inactive':
            assert why, name
    assert wrong == []


def test_the_probe_sees_a_change_of_an_inactive_parameter_when_it_acts():
    """The probe can fail: the outer PID's gains do nothing in mode fuzzy_lead (inactive) and
    change the run in mode pid."""
    fz = pa.configuration('vehicle fuzzy_lead')
    assert 'outer_pid.kp' in inactive_parameters(fz)
    assert pa.probe(pa.perturb(fz, 'outer_pid.kp')).tolist() == pa.probe(fz).tolist()
    pid = pa.configuration('vehicle pid')
    assert 'outer_pid.kp' not in inactive_parameters(pid)
    assert pa.probe(pa.perturb(pid, 'outer_pid.kp')).tolist() != pa.probe(pid).tolist()


def test_inactive_parameters_of_the_shipped_configurations():
    """What the node warns about: in mode pid the fuzzy and lead parameters, in the paper's
    configuration the observer's and the reference's, each with its reason."""
    pid = inactive_parameters(pa.configuration('vehicle pid'))
    assert 'fuzzy.e_gain' in pid and 'lead.gain' in pid and 'fuzzy.de_filter' in pid
    assert 'outer_pid.kp' not in pid and 'observer.depth_noise' not in pid
    paper = inactive_parameters(pa.configuration('paper fuzzy_lead'))
    assert paper['observer.depth_noise'] == 'observer.enabled is false'
    assert 'reference.bandwidth' in paper and 'outer_pid.ki' in paper
    assert 'fuzzy.e_gain' not in paper and 'lead.alpha' not in paper
