"""compose: the nodes in one process run the lockstep step for step as separate processes do.

Family "composition equals separate processes": the same 30 s lockstep run (autopilot.yaml +
sim_lockstep.yaml) once through ``compose --nodes plant controller setpoint recorder`` and once
through the three executables, each started from the path ``ros2 run`` uses, a probe in the
test process taking state and delta_s_cmd (a lockstep participant: the plant waits for it,
so it misses no step under load): the series are equal to the bit (``==``, no
tolerance: both run the same objects in the same order on float64 messages), and the composed
recorder's bag holds every message of the lockstep.
Family "arguments": what compose refuses, and why (exit status 2, nothing left running).
"""

import os
import subprocess

from ament_index_python.packages import get_package_prefix
import numpy as np
import pytest
from ros_helpers import (
    AUTOPILOT_YAML,
    LOCKSTEP_YAML,
    params_args,
    stop_processes,
    wait_for,
    wait_while_progressing,
)
from rosbags.rosbag2 import Reader
from test_lockstep import check_against_core, Probe, STATE_READERS

from auv_depth_control.runtime import make_executor
from auv_plant_sim import compose

DURATION = 30.0   # as test_lockstep's: the step is held from 21.5 s on (40 s before)
STEPS = int(DURATION * 50) + 1


def executable(package, name):
    path = os.path.join(get_package_prefix(package), 'lib', package, name)
    assert os.access(path, os.X_OK), path
    return path


def _run(ros_context, domain_id, tmp_path, commands, subscribers):
    """Start ``commands`` (the plant's process last), probe until the plant's process ends;
    returns the probe's series."""
    executor = make_executor(ros_context)   # EventsExecutor: the probe must keep up
    # The probe is a lockstep participant: the plant waits for it (and compose adds its
    # recorder), so it holds every step however loaded the machine is.
    over = [f'plant_sim:sim.duration:={DURATION}',
            f'plant_sim:sim.wait_for_subscribers:={subscribers}',
            f'plant_sim:sim.recorders:={Probe.NAME}']
    args = params_args(AUTOPILOT_YAML, LOCKSTEP_YAML, overrides=over)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    probe = Probe(ros_context)
    executor.add_node(probe)
    procs = []
    try:
        for i, cmd in enumerate(commands):
            log = open(tmp_path / f'proc{i}.log', 'w')
            procs.append(subprocess.Popen(cmd + args, env=env, stdout=log,
                                          stderr=subprocess.STDOUT))
        last = procs[-1]
        # No bound on the run's wall time: it fails when the probe gets no step for 120 s.
        assert wait_while_progressing(lambda: last.poll() is not None,
                                      lambda: len(probe.state), 120.0, executor), 'run stalled'
        assert last.returncode == 0, (tmp_path / f'proc{len(procs) - 1}.log').read_text()
        wait_for(lambda: len(probe.cmd) >= len(probe.state), 2.0, executor)
    finally:
        stop_processes(procs)
        executor.remove_node(probe)
        probe.destroy_node()
        executor.shutdown()
    for p in procs[:-1]:
        assert p.returncode in (0, -15), p.returncode   # ended cleanly on SIGTERM
    return probe.series()


def test_composed_lockstep_equals_separate_processes(ros_context, domain_id, tmp_path):
    """One process, one executor (with the recorder) = three processes, sample for sample."""
    bag = tmp_path / 'bag'
    composed = _run(ros_context, domain_id, tmp_path, [
        [executable('auv_plant_sim', 'compose'), '--nodes', 'plant', 'controller', 'setpoint',
         'recorder', '--record-args', '-o', str(bag), '-s', 'mcap', '--use-sim-time']],
        STATE_READERS + 1)   # and the composed recorder
    separate = _run(ros_context, domain_id, tmp_path, [
        [executable('auv_depth_control', 'setpoint')],
        [executable('auv_depth_control', 'depth_controller')],
        [executable('auv_plant_sim', 'plant_sim')]], STATE_READERS)
    for c, s in zip(composed, separate):
        assert len(c) >= STEPS - 1, len(c)
        n = min(len(c), len(s))
        assert len(s) >= STEPS - 1, len(s)
        np.testing.assert_array_equal(c[:n], s[:n])   # t, depth, delta_s: exactly
    check_against_core(*composed, [AUTOPILOT_YAML, LOCKSTEP_YAML], DURATION, 'fuzzy_lead')
    with Reader(bag) as r:   # closed (metadata.yaml), every lockstep message in it
        counts = {c.topic: c.msgcount for c in r.connections}
    for topic in ('/state', '/delta_s_cmd', '/depth_setpoint', '/controller_state', '/clock'):
        assert counts.get(topic, 0) >= STEPS - 1, (topic, counts)


@pytest.mark.parametrize('argv, message', [
    (['--nodes', 'plant', 'pilot'], None),                      # unknown node (argparse)
    (['--nodes', 'plant', '--record-args', '-o', 'x'], 'without the recorder'),
])
def test_bad_arguments_exit_2(argv, message, capfd):
    """Unknown nodes and recorder options without the recorder are refused."""
    with pytest.raises(SystemExit) if message is None else _no_raise():
        assert compose.main(['compose'] + argv) == 2
    if message:
        assert message in capfd.readouterr().err


def test_recorder_with_receive_stamps_refused_on_events_executor(tmp_path, domain_id,
                                                                  monkeypatch, capfd):
    """The receive time is only in the MessageInfo, which rclpy 7.1.6's EventsExecutor
    cannot pass: composed, the recorder needs sim time or header stamps."""
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain_id))
    monkeypatch.delenv('AUV_EXECUTOR', raising=False)
    bag = tmp_path / 'bag'
    assert compose.main(['compose', '--nodes', 'recorder', '--record-args', '-o', str(bag)]) \
        == 2
    assert 'needs --use-sim-time or --stamp header' in capfd.readouterr().err


class _no_raise:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def test_composed_without_a_recorder_runs_to_its_end(domain_id, tmp_path):
    """plant controller setpoint only: the setpoint and the sim time in process, nobody reads
    /clock, the run still starts and ends (exit 0)."""
    args = params_args(AUTOPILOT_YAML, LOCKSTEP_YAML, overrides=['plant_sim:sim.duration:=4.0'])
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    r = subprocess.run([executable('auv_plant_sim', 'compose'), '--nodes', 'plant',
                        'controller', 'setpoint'] + args, env=env, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert '4.00 s simulated' in r.stdout + r.stderr
