"""Lossless recording (issue 10): a simulation-time lockstep run recorded by the ``recorder``
executable, with two more reliable readers on every topic, each node in its own process.

Every step of every lockstep topic is in the bag: /clock, state, depth_setpoint, delta_s_cmd
and controller_state each hold every stamp 0, 0.02, ..., DURATION (counted by stamp, once
each). Before the fix 4.8-6.3 % of the steps were missing in a 10 min run (the plant waited
only for the controller; the recorder fell behind and the publishers' history overwrote what
it had not taken yet). ``AUV_RECORDING_DURATION`` sets the simulated time (default 20 s; the
closing note's figure: 600 s). 20 s is enough to fail without the fix: run with the plant not
waiting for the recorder (``sim.recorders:=''``, the old behaviour), 20 s lost 68.7 % of the
steps on this machine at load 25 (11 % in 60 s as first measured: some 110 steps a topic in
20 s). A finished run ends cleanly: no command stamped after the plant stopped (before: the
controller's watchdog sent failsafe commands at the final stamp).
"""

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from ament_index_python.packages import get_package_prefix
import pytest
from ros_helpers import AUTOPILOT_YAML, LOCKSTEP_YAML, params_args, REPO, wait_while_progressing
from rosbags.highlevel import AnyReader

from auv_depth_control.bag.storage import read_lockstep_status

DURATION = float(os.environ.get('AUV_RECORDING_DURATION', '20'))
STEPS = int(round(DURATION * 50)) + 1
LOCKSTEP_TOPICS = ('/clock', '/state', '/depth_setpoint', '/delta_s_cmd', '/controller_state')


def executable(package, name):
    return os.path.join(get_package_prefix(package), 'lib', package, name)


def _env(domain_id):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
    env['PYTHONPATH'] = os.path.join(REPO, 'test') + os.pathsep + env.get('PYTHONPATH', '')
    return env


def stamps_by_topic(bag):
    out = {t: [] for t in LOCKSTEP_TOPICS}
    with AnyReader([Path(bag)]) as r:
        for c, _, data in r.messages(connections=[c for c in r.connections
                                                  if c.topic in out]):
            m = r.deserialize(data, c.msgtype)
            st = m.clock if c.topic == '/clock' else m.header.stamp
            out[c.topic].append(st.sec * 10**9 + st.nanosec)
    return out


@pytest.mark.parametrize('storage', ['sqlite3'])
def test_lockstep_recording_with_two_extra_readers_loses_nothing(tmp_path, domain_id, storage):
    env = _env(domain_id)
    bag = tmp_path / 'bag'
    logs = []

    def start(name, cmd):
        log = open(tmp_path / f'{name}.log', 'w')
        logs.append(log)
        return subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT)

    # Every reader of state: the controller, the recorder, the two extras (when the controller's
    # source probe was a fifth reader, 4 let a loaded plant start before its publisher had
    # matched the recorder: the first 6 states were lost).
    args = params_args(AUTOPILOT_YAML, LOCKSTEP_YAML, overrides=[
        f'plant_sim:sim.duration:={DURATION}', 'plant_sim:sim.wait_for_subscribers:=4',
        'plant_sim:sim.recorders:=recorder'])
    # The recorder at the lowest CPU priority: on this 2-core machine it then falls behind
    # the other five processes (before the fix: 11 % of the steps lost in 60 s).
    procs = {
        'recorder': start('recorder', ['nice', '-n', '19',
                                       executable('auv_depth_control', 'recorder'),
                                       '-o', str(bag), '-s', storage, '--stamp', 'header']),
        'extra1': start('extra1', [sys.executable, os.path.join(REPO, 'test',
                                                                'extra_subscriber.py'), 'x1']),
        'extra2': start('extra2', [sys.executable, os.path.join(REPO, 'test',
                                                                'extra_subscriber.py'), 'x2']),
        'setpoint': start('setpoint', [executable('auv_depth_control', 'setpoint'), *args]),
        'controller': start('controller', [executable('auv_depth_control', 'depth_controller'),
                                           *args]),
        'plant': start('plant', [executable('auv_plant_sim', 'plant_sim'), *args]),
    }
    try:
        # No bound on the run's wall time (a loaded machine makes it slow, not wrong: the
        # recorder at nice 19 beside busy processes gets little CPU and the plant waits for
        # it); it fails when the bag stops growing for 120 s, i.e. the run is stuck.
        def bag_bytes():
            return sum(f.stat().st_size for f in bag.glob('*') if f.is_file()) \
                if bag.is_dir() else 0
        assert wait_while_progressing(lambda: procs['plant'].poll() is not None, bag_bytes,
                                      120.0), 'the lockstep run made no progress for 120 s'
        assert procs['plant'].returncode == 0
        # Past the controller's watchdog timeout (0.5 s): a failsafe command sent after the
        # run's end would be in the bag.
        time.sleep(1.5)
        procs['recorder'].send_signal(signal.SIGINT)
        assert procs['recorder'].wait(timeout=20) == 0
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()
        for log in logs:
            log.close()
    print((tmp_path / 'plant.log').read_text().strip().splitlines()[-1])
    got = stamps_by_topic(bag)
    want = set(range(0, STEPS * 20_000_000, 20_000_000))
    lost = {t: len(want - set(v)) for t, v in got.items()}
    dup = {t: len(v) - len(set(v)) for t, v in got.items()}
    total = len(want) * len(LOCKSTEP_TOPICS)
    print(f'{DURATION} s sim: lost {sum(lost.values())} of {total} '
          f'({100 * sum(lost.values()) / total:.2f} %) {lost}, duplicates {dup}')
    assert lost == {t: 0 for t in LOCKSTEP_TOPICS}
    assert read_lockstep_status(bag) == ('complete', (STEPS - 1) * 20_000_000)
    # A finished run ends cleanly: no command after the last step (before the fix: failsafe
    # commands stamped with the final time, 16 of them in a 600 s run).
    assert dup['/delta_s_cmd'] == dup['/controller_state'] == 0, dup
