"""Flood study (issue 18): a depth_controller process fed a good 50 Hz state (and a 10 Hz
setpoint) while hostile publishers flood ``state``; measures the command gaps and the
failsafe steps during the flood, and the flood's achieved rate.

    python tools/flood_study.py [--rates 3000,10000,20000] [--procs N] [--seconds S]
                                [--kind dup|valid|stale|garbage] [--trigger timer|event]

Run with your own ROS_DOMAIN_ID after ``source scripts/env.sh``. One line per rate:
achieved flood rate (all processes), commands in the window, largest and p99 gap between two
commands, failsafe steps (controller_state with failsafe_active), refused flood samples
(the controller's rejected_state_samples, /diagnostics), the load."""

import argparse
import os
import subprocess
import sys
import threading
import time

from ament_index_python.packages import get_package_prefix
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from auv_depth_control.runtime import CONTROL_QOS
from auv_interfaces.msg import ControllerState, DepthPlaneState, DepthSetpoint, SternPlaneCommand

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


class Good(Node):
    def __init__(self):
        super().__init__('good_source')
        self.on = True
        self.depth = 5.0
        self.cmd, self.cs = [], []
        self.state_pub = self.create_publisher(DepthPlaneState, 'state', CONTROL_QOS)
        self.sp_pub = self.create_publisher(DepthSetpoint, 'depth_setpoint', CONTROL_QOS)
        self.create_subscription(SternPlaneCommand, 'delta_s_cmd',
                                 lambda m: self.cmd.append(time.monotonic()), CONTROL_QOS)
        self.create_subscription(ControllerState, 'controller_state',
                                 lambda m: self.cs.append((time.monotonic(), m.failsafe_active,
                                                           m.rejected_state_samples)),
                                 CONTROL_QOS)
        self.create_timer(0.02, self._state)
        self.create_timer(0.1, self._sp)

    def _state(self):
        m = DepthPlaneState()
        m.header.stamp = self.get_clock().now().to_msg()
        m.header.frame_id = 'base_link_frd'
        m.depth = self.depth
        self.depth += 1e-4
        self.state_pub.publish(m)

    def _sp(self):
        m = DepthSetpoint()
        m.header.stamp = self.get_clock().now().to_msg()
        m.depth = 5.0
        self.sp_pub.publish(m)


def spin_until(ex, cond, timeout):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.01)
        if cond():
            return True
    return False


def one(ex, good, rate, procs, seconds, kind):
    per = rate / procs
    fl = [subprocess.Popen([sys.executable, os.path.join(REPO, 'test', 'flood_source.py'),
                            str(per), str(seconds), '0.5', '--kind', kind],
                           stdout=subprocess.PIPE, text=True) for _ in range(procs)]
    lines = [[] for _ in fl]
    readers = [threading.Thread(target=lambda p=p, out=out: out.extend(
        (time.monotonic(), x.split()) for x in p.stdout), daemon=True)
        for p, out in zip(fl, lines)]
    for r in readers:
        r.start()
    assert spin_until(ex, lambda: all(lines), 30.0), 'flood did not start'
    t_start = max(x[0][0] for x in lines) + 0.2
    load0 = os.getloadavg()[0]
    spin_until(ex, lambda: all(p.poll() is not None for p in fl), seconds + 30.0)
    for r in readers:
        r.join(5.0)
    t_end = min(x[-1][0] for x in lines)
    sent = sum(int(x[-1][1][0]) for x in lines)
    took = max(float(x[-1][1][1]) for x in lines)
    times = [t for t in good.cmd if t_start <= t <= t_end]
    gaps = sorted(b - a for a, b in zip([t_start] + times, times + [t_end]))
    p99 = gaps[min(len(gaps) - 1, int(0.99 * len(gaps)))]
    cs = [c for c in good.cs if t_start <= c[0] <= t_end]
    failsafe = sum(1 for c in cs if c[1])
    refused = cs[-1][2] - cs[0][2] if cs else 0
    print(f'flood {rate:.0f} Hz asked ({procs} proc, {kind}): achieved {sent / took:.0f} Hz; '
          f'window {t_end - t_start:.2f} s: {len(times)} commands, gap max '
          f'{gaps[-1] * 1e3:.1f} ms p99 {p99 * 1e3:.1f} ms; failsafe steps {failsafe} of '
          f'{len(cs)}; refused {refused}; load {load0:.1f}', flush=True)
    return gaps[-1], p99, failsafe


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--rates', default='3000,10000,20000')
    ap.add_argument('--procs', type=int, default=2)
    ap.add_argument('--seconds', type=float, default=5.0)
    ap.add_argument('--kind', default='dup')
    ap.add_argument('--trigger', default='timer')
    a = ap.parse_args()
    exe = os.path.join(get_package_prefix('auv_depth_control'), 'lib', 'auv_depth_control',
                       'depth_controller')
    cfg = os.path.join(REPO, 'config', 'autopilot.yaml')
    log = open(os.environ.get('FLOOD_LOG', '/tmp/flood_controller.log'), 'w')
    ctrl = subprocess.Popen([exe, '--ros-args', '--params-file', cfg, '-p',
                             f'trigger:={a.trigger}'], stdout=log, stderr=subprocess.STDOUT)
    rclpy.init()
    good = Good()
    ex = SingleThreadedExecutor()
    ex.add_node(good)
    try:
        assert spin_until(ex, lambda: len(good.cs) > 50 and not good.cs[-1][1], 40.0), \
            'no closed loop'
        for r in a.rates.split(','):
            one(ex, good, float(r), a.procs, a.seconds, a.kind)
            spin_until(ex, lambda: False, 2.0)
    finally:
        ctrl.terminate()
        ctrl.wait(10)
        log.close()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
