"""Bring your own vehicle from a recorded bag (issue 22): the identification manoeuvre run by
the real nodes in their own processes (plant in simulation-time lockstep, the controller's
command remapped through ``ident_manoeuvre``, the recorder a named lockstep participant), the
bag written by the project's recorder (MCAP), then ``identify`` on that bag: the REMUS 100's
pitch row at 1.5 m/s within 10 % of the plant's own linearization (the issue's target)."""

import subprocess

from ros2_cli import executable, ros_env
from ros_helpers import AUTOPILOT_YAML, LOCKSTEP_YAML, params_args, stop_processes
import yaml

from auv_depth_control.identify import main as identify_main
from auv_plant_sim.remus import linearize, RemusModel


def test_identify_from_a_bag_recorded_through_the_nodes(domain_id, tmp_path):
    env = ros_env(domain_id)
    bag = tmp_path / 'ident_1.5'
    files = (AUTOPILOT_YAML, LOCKSTEP_YAML)
    logs = []

    def start(pkg, exe, args):
        log = open(tmp_path / f'{exe}.log', 'w')
        logs.append(log)
        return subprocess.Popen([executable(pkg, exe)] + args, env=env, stdout=log,
                                stderr=subprocess.STDOUT)
    procs = [
        start('auv_depth_control', 'setpoint', params_args(
            *files, overrides=['setpoint:initial_depth:=10.0', 'setpoint:step_depths:=[10.0]'])),
        start('auv_depth_control', 'depth_controller',
              params_args(*files, overrides=['depth_controller:actuator_monitor.enabled:=false'])
              + ['-r', 'delta_s_cmd:=delta_s_cmd_nominal']),
        # A short manoeuvre: harmonics 1-10 of 2 pi / 25 s (0.25-2.5 rad/s), two periods.
        start('auv_depth_control', 'ident_manoeuvre', params_args(overrides=[
            'amplitude:=0.05', 'period:=25.0', 'periods:=2', 'harmonics:=[1.0, 10.0]',
            'start_delay:=5.0', 'fade:=3.0'])),
        start('auv_depth_control', 'recorder', ['-o', str(bag), '--use-sim-time', '-t',
                                                '/state', '/delta_s_cmd', '/joint_states']),
    ]
    try:
        plant = start('auv_plant_sim', 'plant_sim', params_args(*files, overrides=[
            'plant_sim:model.preset:=remus100', 'plant_sim:remus.speed:=1.5',
            'plant_sim:initial.depth:=10.0', 'plant_sim:noise.depth_std:=0.02',
            'plant_sim:sim.duration:=65.0', 'plant_sim:sim.recorders:=recorder']))
        assert plant.wait(timeout=600) == 0, (tmp_path / 'plant_sim.log').read_text()
    finally:
        procs[-1].send_signal(2)   # the recorder closes its bag on SIGINT
        try:
            procs[-1].wait(timeout=30)
        except subprocess.TimeoutExpired:
            pass
        stop_processes(procs)
        for log in logs:
            log.close()
    manoeuvre = (tmp_path / 'ident_manoeuvre.log').read_text()
    assert 'manoeuvre complete' in manoeuvre, manoeuvre
    assert identify_main([str(bag), '--out', str(tmp_path / 'id'), '--skip', '5']) == 0
    e = yaml.safe_load((tmp_path / 'id' / 'family.yaml').read_text())['family'][0]
    assert e['structure'] == 'heave_pitch' and abs(e['speed'] - 1.5) < 0.01
    assert e['fin_angle'] == 'measured fin angle'   # from joint_states
    lin = linearize(RemusModel(), 1.5)
    truth = {'M_w': lin.a4[1, 0], 'M_q': lin.a4[1, 1], 'M_theta': lin.a4[1, 3],
             'M_delta_s': lin.b4[1, 0]}
    for name, v in truth.items():
        got = e['coefficients'][name][0]
        assert abs(got - v) <= 0.1 * abs(v), (name, got, v)
    plant = yaml.safe_load((tmp_path / 'id' / 'plant_1.50.yaml').read_text())
    assert plant['plant_sim']['ros__parameters']['model.source'] == 'heave_pitch'
