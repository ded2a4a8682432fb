"""Watchdog: stale state or setpoint -> the configured safe command once the timeout has passed,
reported in controller_state and /diagnostics; control resumes by itself when data returns.

Every wait is on a condition, with a timeout that only catches a hang: the detection time is
printed, and measured (medians over repeated runs) by bench/latency.py, where a wall-clock
figure belongs. Two bounds hold whatever the load and are checked here: the safe command
comes no earlier than the timeout after the last state was sent, and no later than a few of
the controller's own diagnostics periods past the timeout, counted by their stamps (a
starved process runs fewer periods, not more, so the count only grows with a late watchdog).
"""

import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import pytest
from rclpy.node import Node
from ros_helpers import AUTOPILOT_YAML, params_args, wait_for

from auv_depth_control.controller_node import DepthControllerNode
from auv_depth_control.runtime import CONTROL_QOS
from auv_depth_control.setpoint_node import SetpointNode
from auv_interfaces.msg import ControllerState, DepthPlaneState

TIMEOUT = 0.3      # s, watchdog.timeout
SAFE = 0.05        # rad, failsafe.delta_s
RATE = 50.0        # Hz
DIAG = 0.1         # s, diagnostics_period
# diagnostics published between the cut and the safe command: the timeout and one watchdog
# period (at most 50 ms) are 3-4 of them (2-4 seen); 2 more for the phase (+0.3 s fails)
MAX_DIAG = round((TIMEOUT + 0.05) / DIAG) + 2


class StateSource(Node):
    """Publishes a plausible state at 50 Hz while ``on``; records controller outputs."""

    def __init__(self, context):
        super().__init__('state_source', context=context)
        self.on = True
        self.last_sent = None
        self.last_stamp = None     # s, system clock (the nodes' clock)
        self.outputs = []          # (monotonic arrival, ControllerState)
        self.diag = []
        self.pub = self.create_publisher(DepthPlaneState, 'state', CONTROL_QOS)
        self.create_subscription(ControllerState, 'controller_state',
                                 lambda m: self.outputs.append((time.monotonic(), m)),
                                 CONTROL_QOS)
        self.create_subscription(DiagnosticArray, '/diagnostics',
                                 lambda m: self.diag.append(m), 10)
        self.create_timer(1.0 / RATE, self._tick)

    def _tick(self):
        if not self.on:
            return
        m = DepthPlaneState()
        m.header.stamp = self.get_clock().now().to_msg()
        m.depth = 5.0
        self.pub.publish(m)
        self.last_sent = time.monotonic()
        self.last_stamp = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9


@pytest.mark.parametrize('trigger', ['timer', 'event'])
@pytest.mark.parametrize('stop', ['state', 'setpoint'])
def test_stale_data_gives_safe_command_then_resumes(ros_context, executor, stop, trigger):
    """Stop one input stream: failsafe within the timeout; restart it: control resumes."""
    over = [f'depth_controller:watchdog.timeout:={TIMEOUT}',
            f'depth_controller:setpoint.timeout:={TIMEOUT}',
            f'depth_controller:trigger:={trigger}',
            f'depth_controller:failsafe.delta_s:={SAFE}',
            f'depth_controller:diagnostics_period:={DIAG}']
    args = params_args(AUTOPILOT_YAML, overrides=over)
    src = StateSource(ros_context)
    sp = SetpointNode(context=ros_context, cli_args=args)
    ctrl = DepthControllerNode(context=ros_context, cli_args=args)
    for n in (src, sp, ctrl):
        executor.add_node(n)

    def controlling():
        return bool(src.outputs) and not src.outputs[-1][1].failsafe_active

    assert wait_for(controlling, 10.0, executor), 'control never started'
    assert wait_for(lambda: any(s.level == DiagnosticStatus.OK or
                                s.level == DiagnosticStatus.WARN
                                for d in src.diag[-1:] for s in d.status
                                if s.name.endswith('depth autopilot')), 5.0, executor)
    # Cut the stream.
    if stop == 'state':
        src.on = False
        t_cut, w_cut = src.last_sent, src.last_stamp
    else:
        executor.remove_node(sp)
        t_cut, w_cut = time.monotonic(), time.time()
    n0 = len(src.outputs)
    # The first safe command for this stream (a starved process may make the other stream
    # late first: a failsafe of its own, seen at load 15 beside a niced run, not this test's).
    def ours(m):
        return m.failsafe_active and stop in m.failsafe_reason
    assert wait_for(lambda: any(ours(m) for _, m in src.outputs[n0:]), 10.0,
                    executor), 'no failsafe'
    t_fs, m_fs = next((t, m) for t, m in src.outputs[n0:] if ours(m))
    latency = t_fs - t_cut
    # Detection needs the timeout plus at most one control period (timer) or one watchdog
    # period (event: min(50 ms, timeout / 4) = 50 ms), plus delivery (a few ms idle): printed.
    print(f'{stop} stopped, trigger {trigger}: safe command received {latency * 1e3:.0f} ms '
          f'after the cut (timeout {TIMEOUT * 1e3:.0f} ms)')
    if stop == 'state':   # the last state was sent at t_cut: a watchdog never fires earlier
        assert latency >= TIMEOUT - 1e-3, latency
    fs_stamp = m_fs.header.stamp.sec + m_fs.header.stamp.nanosec * 1e-9
    periods = [d for d in src.diag
               if w_cut < d.header.stamp.sec + d.header.stamp.nanosec * 1e-9 < fs_stamp]
    print(f'  {len(periods)} diagnostics periods of the controller in between (at most '
          f'{MAX_DIAG})')
    assert len(periods) <= MAX_DIAG, (len(periods), latency)
    assert wait_for(lambda: abs(src.outputs[-1][1].delta_s - SAFE) < 1e-12, 10.0, executor)
    assert wait_for(lambda: any(s.level == DiagnosticStatus.ERROR for s in src.diag[-1].status),
                    10.0, executor)
    # Restore it: control resumes by itself.
    if stop == 'state':
        src.on = True
    else:
        executor.add_node(sp)
    assert wait_for(controlling, 10.0, executor), 'control did not resume'
    assert ctrl.autopilot.stale_events >= 1
