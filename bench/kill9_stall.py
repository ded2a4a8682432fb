"""The plant's state stream across repeated ``kill -9`` of the controller (issue 20's stall).

Starts what test_process_faults starts (recorder writing sqlite3, plant_sim, depth_controller,
setpoint; config/autopilot.yaml with the test's ideal-hold overrides, wall-clock mode) on its
own ROS_DOMAIN_ID, and a probe in this process subscribing ``state`` and ``controller_state``.
Then, ``--cycles`` times: SIGKILL the controller, watch the state for ``--outage`` s, restart
the controller with the same command line, wait for its first controller_state and
``--kill-after`` s more. Per kill it prints the states that arrived in the outage (the test
asks for at least half of 50 Hz) and the largest gap between the plant's own stamps of the
states around the kill (the plant's clock at publication: a gap there means the plant did not
publish, whatever the delivery). A cycle with fewer than half the states is a stall.

What it showed (2026-12-18, load 9-14 on 2 cores; a one-off timing print in the plant and gdb
were used beside it, not committed). With the lead's start-up without scipy.signal (d9f2b71
re-applied): stalls after about 1 kill in 30 (this script: 1 of 60; earlier versions of it: 4
of 107), two kinds:

- the plant's stamps have a ~1.0 s gap that starts within 10 ms of the kill: one ``publish``
  call of the plant's wall step took 0.987 s. gdb on such a call: the main thread in
  rcl_publish -> Fast DDS synchronous write -> ``SharedMemTransport::send`` ->
  ``SharedMemManager::Port::try_push``, holding the writer's mutex (the event thread waits for
  it in ``StatefulWriter::perform_nack_supression``);
- the plant's stamps are continuous but no state reaches the probe for ~1 s (0 states in the
  outage: test_process_faults' ``(0, 47.5)``); they arrive late.

1.0 s is Fast DDS's default shared-memory ``healthy_check_timeout_ms``. Both fit a process
killed inside a shared-memory push, holding the interprocess mutex of a reader's port until
Fast DDS's health check gives up on it; that is not proven. On main (dbfffce, 671606f:
scipy.signal imported, the slow start-up) it happens too, and mostly on the **first** kill,
made about 1 s after the processes started (``--cycles 1``): 3 of 8 first kills (1, 7 and 11
states in the outage, the plant's stamps continuous) against 0 of 50 later kills (and 0 of 25
with an earlier version whose first kill came 3 s after the start). So the stall is not made
by the faster start-up. A likely reading: the faster start-up makes test_process_faults kill
the controller sooner after the other processes started, while discovery is still running,
where a kill stalls the stream far more often.

    source scripts/env.sh && python bench/kill9_stall.py --domain D --cycles 40
"""

import argparse
import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import threading
import time

from ament_index_python.packages import get_package_prefix
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from auv_depth_control.runtime import CONTROL_QOS, stamp_to_sec
from auv_interfaces.msg import ControllerState, DepthPlaneState

__all__ = ['main']

CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'autopilot.yaml'
OVERRIDES = ('plant_sim:actuator.limit:=0.0', 'plant_sim:actuator.rate_limit:=0.0',
             'plant_sim:actuator.time_constant:=0.0',
             'plant_sim:actuator.command_timeout:=0.0',
             'depth_controller:setpoint.timeout:=0.5')
STATE_RATE = 50.0   # Hz, sim.publish_rate_hz of config/autopilot.yaml


def _exe(package, name):
    return os.path.join(get_package_prefix(package), 'lib', package, name)


class _Probe(Node):
    def __init__(self, context):
        super().__init__('stall_probe', context=context)
        self.state, self.cs = [], []   # (monotonic arrival, stamp s), monotonic arrival
        self.create_subscription(DepthPlaneState, 'state', lambda m: self.state.append(
            (time.monotonic(), stamp_to_sec(m.header.stamp))), CONTROL_QOS)
        self.create_subscription(ControllerState, 'controller_state',
                                 lambda m: self.cs.append(time.monotonic()), CONTROL_QOS)


def _wait(cond, timeout):
    end = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > end:
            return False
        time.sleep(0.01)
    return True


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--domain', type=int, required=True)
    ap.add_argument('--cycles', type=int, default=20)
    ap.add_argument('--outage', type=float, default=1.0, help='s the controller stays dead')
    ap.add_argument('--kill-after', type=float, default=1.5,
                    help="s after the restarted controller's first controller_state")
    ap.add_argument('--out', help='logs and bag here (default: a temporary folder)')
    a = ap.parse_args(argv)
    out = Path(a.out or tempfile.mkdtemp(prefix='kill9_stall_'))
    out.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, ROS_DOMAIN_ID=str(a.domain),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
    args = ['--ros-args', '--params-file', str(CONFIG)]
    for o in OVERRIDES:
        args += ['-p', o]
    starts = {}

    def start(name, cmd):
        starts[name] = starts.get(name, 0) + 1
        with open(out / f'{name}.{starts[name]}.log', 'w') as log:
            return subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT)

    controller = [_exe('auv_depth_control', 'depth_controller')] + args + \
        ['-p', 'delta_rate_limit:=0.0']
    procs = {}
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=a.domain)
    probe = _Probe(ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(probe)
    stop = threading.Event()

    def spin():
        while not stop.is_set():
            ex.spin_once(timeout_sec=0.05)

    spinner = threading.Thread(target=spin, daemon=True)
    spinner.start()
    stalls, worst = 0, 0.0
    try:
        procs['recorder'] = start('recorder', [
            _exe('auv_depth_control', 'recorder'), '-o', str(out / 'bag'), '-s', 'sqlite3',
            '--discovery-period', '0.05', '--flush-period', '0.2'])
        procs['plant'] = start('plant', [_exe('auv_plant_sim', 'plant_sim')] + args)
        procs['controller'] = start('controller', controller)
        procs['setpoint'] = start('setpoint', [_exe('auv_depth_control', 'setpoint')] + args)
        if not _wait(lambda: len(probe.cs) > 50, 60.0):
            sys.exit(f'no controller_state within 60 s (logs: {out})')
        half = 0.5 * (a.outage - 0.05) * STATE_RATE
        print(f'# load {os.getloadavg()[0]:.1f}; a stall: fewer than {half:.0f} states in '
              f'the {a.outage - 0.05:.2f} s after a kill; logs in {out}')
        for k in range(a.cycles):
            t_kill = time.monotonic()
            procs['controller'].send_signal(signal.SIGKILL)
            procs['controller'].wait()
            time.sleep(a.outage)
            arrived = sum(1 for t, _ in probe.state if t > t_kill + 0.05)
            t_restart = time.monotonic()
            procs['controller'] = start('controller', controller)
            up = _wait(lambda: probe.cs and probe.cs[-1] > t_restart, 60.0)
            time.sleep(a.kill_after)
            # The plant's stamps of every state sent from 0.2 s before the kill to the
            # restart, late arrivals included.
            near = sorted(s for t, s in probe.state if t > t_kill - 0.2)
            t0 = near[0] if near else None
            near = [s for s in near if s <= t0 + 0.2 + a.outage] if near else []
            gap = max((b - c for c, b in zip(near, near[1:])), default=float('nan'))
            stall = arrived < half
            stalls += stall
            worst = max(worst, gap) if gap == gap else worst
            print(f'kill {k:3d}: {arrived:3d} states in the outage, largest gap of the '
                  f"plant's stamps {gap:.3f} s{'  STALL' if stall else ''}"
                  f"{'' if up else '  (restarted controller silent for 60 s)'}", flush=True)
        print(f'# {stalls} stall(s) in {a.cycles} kills; largest stamp gap {worst:.3f} s; '
              f'load {os.getloadavg()[0]:.1f}')
    finally:
        stop.set()
        spinner.join(timeout=2.0)
        for name, p in procs.items():
            if p.poll() is None:
                p.send_signal(signal.SIGINT if name == 'recorder' else signal.SIGTERM)
        for p in procs.values():
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        ex.shutdown()
        probe.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return 1 if stalls else 0


if __name__ == '__main__':
    sys.exit(main())
