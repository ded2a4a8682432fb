"""Reliability of the controller node under hostile inputs (issue 10), each over real DDS with
the node in its own process started from the path `ros2 run` uses:

- flood: a 10 kHz flood of duplicate-stamp state samples for 3 s never stops the control loop
  nor the watchdog. The good 50 Hz state stops when the flood starts: from then on the timer
  trigger steps at 50 Hz (the failsafe once the state is stale), the event trigger's watchdog
  sends the failsafe every 50 ms once the state is stale (``watchdog.timeout`` 0.5 s). Measured:
  the largest gap between two commands from flood start + 0.7 s to its end (before the fix:
  1.1-2.6 s, rclpy's throttled logging of each rejected sample cost 0.9 ms and the
  EventsExecutor's timers waited behind the backlog).
"""

import os
import subprocess
import sys
import threading
import time

from ament_index_python.packages import get_package_prefix
import pytest
from rclpy.node import Node
from ros_helpers import AUTOPILOT_YAML, params_args, REPO, wait_for

from auv_depth_control.runtime import CONTROL_QOS, Periodic, Throttle
from auv_interfaces.msg import DepthPlaneState, DepthSetpoint, SternPlaneCommand

pytestmark = pytest.mark.timing

FLOOD_RATE = 10000.0   # Hz
FLOOD_TIME = 3.0       # s
MAX_GAP = 0.25         # s between two commands under the flood (50 Hz loop: 20 ms nominal)


def executable(package, name):
    return os.path.join(get_package_prefix(package), 'lib', package, name)


class Probe(Node):
    """Feeds a plausible 50 Hz state and a 10 Hz setpoint; records command arrival times."""

    def __init__(self, context):
        super().__init__('probe', context=context)
        self.cmd_times = []
        self.state_on = True
        self.state_pub = self.create_publisher(DepthPlaneState, 'state', CONTROL_QOS)
        self.sp_pub = self.create_publisher(DepthSetpoint, 'depth_setpoint', CONTROL_QOS)
        self.create_subscription(SternPlaneCommand, 'delta_s_cmd',
                                 lambda m: self.cmd_times.append(time.monotonic()), CONTROL_QOS)
        self.create_timer(0.02, self._state)
        self.create_timer(0.1, self._setpoint)

    def _state(self):
        if not self.state_on:
            return
        m = DepthPlaneState()
        m.header.stamp = self.get_clock().now().to_msg()
        m.depth = 5.0
        self.state_pub.publish(m)

    def _setpoint(self):
        m = DepthSetpoint()
        m.header.stamp = self.get_clock().now().to_msg()
        m.depth = 5.0
        self.sp_pub.publish(m)


def _env(domain_id):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    env['PYTHONPATH'] = os.path.join(REPO, 'test') + os.pathsep + env.get('PYTHONPATH', '')
    return env


@pytest.mark.parametrize('trigger', ['timer', 'event'])
def test_flood_of_duplicate_stamps_keeps_the_loop_running(ros_context, executor, domain_id,
                                                          tmp_path, trigger):
    """10 kHz of duplicate-stamp state samples for 3 s: the command stream never stops for
    more than MAX_GAP (before the fix: 1.6-2.8 s with no command at all)."""
    env = _env(domain_id)
    log = open(tmp_path / 'controller.log', 'w')
    ctrl = subprocess.Popen(
        [executable('auv_depth_control', 'depth_controller'),
         *params_args(AUTOPILOT_YAML, overrides=[f'trigger:={trigger}'])],
        env=env, stdout=log, stderr=subprocess.STDOUT)
    try:
        probe = Probe(ros_context)
        executor.add_node(probe)
        assert wait_for(lambda: len(probe.cmd_times) > 25, 30.0, executor), 'no control'
        flood = subprocess.Popen([sys.executable, os.path.join(REPO, 'test', 'flood_source.py'),
                                  str(FLOOD_RATE), str(FLOOD_TIME), '0.5'],
                                 env=env, stdout=subprocess.PIPE, text=True)
        lines = []
        reader = threading.Thread(target=lambda: lines.extend(
            (time.monotonic(), line) for line in flood.stdout), daemon=True)
        reader.start()
        assert wait_for(lambda: lines, 30.0, executor), 'flood did not start'
        t_start = lines[0][0]
        probe.state_on = False
        t0 = time.monotonic()
        while flood.poll() is None and time.monotonic() - t0 < 30.0:
            executor.spin_once(timeout_sec=0.01)
        reader.join(5.0)
        t_end = lines[-1][0]
        sent = int(lines[-1][1])
        times = [t for t in probe.cmd_times if t_start + 0.7 <= t <= t_end]
        gaps = [b - a for a, b in zip([t_start + 0.7] + times, times + [t_end])]
        gap = max(gaps)
        print(f'trigger {trigger}: {sent} duplicate samples sent in {FLOOD_TIME} s, '
              f'{len(times)} commands in {t_end - t_start - 0.7:.2f} s, '
              f'largest gap {gap * 1e3:.1f} ms')
        assert sent > FLOOD_RATE * FLOOD_TIME * 0.3, sent
        assert gap < MAX_GAP, gap
    finally:
        ctrl.terminate()
        ctrl.wait(timeout=10)
        log.close()


class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_periodic_runs_from_poll_when_the_timer_is_late_and_never_twice():
    """A late timer is covered by poll(); the timer's late tick is then skipped; phase kept."""
    clock, runs = FakeClock(), []
    task = Periodic(0.02, lambda: runs.append(clock.t), clock=clock)
    task.from_timer()                 # t = 0: first run
    for k in range(1, 200):           # the timer is starved; inputs arrive every 1 ms
        clock.t = k * 0.001
        task.poll()
    assert len(runs) == 10            # 0, 0.025, 0.045, ... : one per period
    assert max(b - a for a, b in zip(runs, runs[1:])) <= 0.026
    clock.t = runs[-1] + 0.001        # the starved timer tick finally comes: skipped
    task.from_timer()
    assert len(runs) == 10


def test_throttle_passes_one_call_per_period():
    clock = FakeClock()
    th = Throttle(2.0, clock=clock)
    assert th.ready()
    clock.t = 1.9
    assert not th.ready()
    clock.t = 2.0
    assert th.ready()
    assert th.suppressed == 1
