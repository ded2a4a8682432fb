"""Runtime safety of the controller node over real DDS (issue 18), each with a probe in the
test process:

- a rate limit holds through a parameter change: lowering ``delta_limit`` far below the
  command in force is refused with its reason (the old value stays), and no published command
  ever exceeds the limit in force or moves faster than the rate limit;
- ControllerState carries no NaN before the first state, nor while every state is refused:
  0.0 with ``failsafe_active`` and its reason (vehicle configuration: every part on).
"""

import math

import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from ros_helpers import AUTOPILOT_YAML, params_args, wait_for

from auv_depth_control.controller_node import DepthControllerNode
from auv_depth_control.runtime import CONTROL_QOS
from auv_interfaces.msg import ControllerState, DepthPlaneState, DepthSetpoint, SternPlaneCommand


class Feeder(Node):
    """State at 50 Hz (``depth``; NaN-free unless told), setpoint at 10 Hz; records commands
    and controller states."""

    def __init__(self, context, depth=0.0, target=60.0):
        super().__init__('feeder', context=context)
        self.depth, self.target, self.on = depth, target, True
        self.cmds, self.cs = [], []
        self.state_pub = self.create_publisher(DepthPlaneState, 'state', CONTROL_QOS)
        self.sp_pub = self.create_publisher(DepthSetpoint, 'depth_setpoint', CONTROL_QOS)
        self.create_subscription(SternPlaneCommand, 'delta_s_cmd', self.cmds.append,
                                 CONTROL_QOS)
        self.create_subscription(ControllerState, 'controller_state', self.cs.append,
                                 CONTROL_QOS)
        self.create_timer(0.02, self._state)
        self.create_timer(0.1, self._sp)

    def _state(self):
        if self.on:
            m = DepthPlaneState()
            m.header.stamp = self.get_clock().now().to_msg()
            m.depth = self.depth
            self.state_pub.publish(m)

    def _sp(self):
        if self.target is not None:
            m = DepthSetpoint()
            m.header.stamp = self.get_clock().now().to_msg()
            m.depth = self.target
            self.sp_pub.publish(m)


def test_rate_limit_holds_through_a_delta_limit_change(ros_context, executor):
    ctrl = DepthControllerNode(context=ros_context, cli_args=params_args(
        AUTOPILOT_YAML, overrides=['mode:=pid', 'delta_limit:=0.33', 'delta_rate_limit:=0.25']))
    feeder = Feeder(ros_context)
    for n in (ctrl, feeder):
        executor.add_node(n)
    assert wait_for(lambda: feeder.cmds and abs(feeder.cmds[-1].delta_s) > 0.329, 20.0,
                    executor), feeder.cmds[-1:]
    n0 = len(feeder.cmds)
    res = ctrl.set_parameters([Parameter('delta_limit', Parameter.Type.DOUBLE, 0.045)])[0]
    assert not res.successful
    assert res.reason.startswith('delta_limit: 0.045 rad is below the command in force'), \
        res.reason
    assert ctrl.get_parameter('delta_limit').value == 0.33
    assert ctrl.autopilot.ctrl.config.delta_limit == 0.33
    # Down in steps the rate limit can follow (0.25 rad/s x 0.02 s = 0.005 rad a period),
    # with the command following, and no command stamped after a change (the controller's own
    # clock at its step; the change is made between two callbacks of this one-thread executor)
    # above the limit then in force, however many were still on their way here.
    limits = [(ctrl.get_clock().now().nanoseconds * 1e-9, len(feeder.cmds), 0.33)]
    for lim in (0.326, 0.322, 0.318):
        assert wait_for(lambda: len(feeder.cmds) > limits[-1][1] + 5, 20.0, executor)
        res = ctrl.set_parameters([Parameter('delta_limit', Parameter.Type.DOUBLE, lim)])[0]
        assert res.successful, res.reason
        limits.append((ctrl.get_clock().now().nanoseconds * 1e-9, len(feeder.cmds), lim))
    assert wait_for(lambda: len(feeder.cmds) > limits[-1][1] + 25, 20.0, executor)
    cmds = [c.delta_s for c in feeder.cmds]
    stamps = [c.header.stamp.sec + c.header.stamp.nanosec * 1e-9 for c in feeder.cmds]
    for (w0, _, lim), (w1, _, _) in zip(limits, limits[1:] + [(float('inf'), 0, None)]):
        in_force = [d for d, t in zip(cmds, stamps) if w0 < t < w1]
        assert in_force and all(abs(d) <= lim + 1e-12 for d in in_force), lim
    steps = [abs(b - a) for a, b in zip(cmds[n0:], cmds[n0 + 1:])]
    assert max(steps) <= 0.25 * 0.02 + 1e-9, max(steps)
    assert abs(cmds[-1]) == pytest.approx(0.318)


def _nan_fields(m):
    """Non-finite fields, but for those of the parts that are off (NaN = not computed)."""
    return [f for f in m.get_fields_and_field_types() if isinstance(getattr(m, f), float)
            and not math.isfinite(getattr(m, f))]


def test_controller_state_has_no_nan_before_the_first_state_nor_while_refused(ros_context,
                                                                              executor):
    ctrl = DepthControllerNode(context=ros_context, cli_args=params_args(
        AUTOPILOT_YAML, overrides=['trigger:=timer']))
    feeder = Feeder(ros_context, depth=5.0, target=None)
    feeder.on = False
    for n in (ctrl, feeder):
        executor.add_node(n)
    assert wait_for(lambda: len(feeder.cs) >= 10, 20.0, executor)
    early = list(feeder.cs)
    assert all(m.failsafe_active and m.failsafe_reason == 'no state received' for m in early)
    bad = {f for m in early for f in _nan_fields(m)}
    assert not bad, f'NaN before the first state: {sorted(bad)}'
    feeder.depth, feeder.on = -900.0, True     # every state refused (out of range)
    feeder.target = 5.0
    n0 = len(feeder.cs)
    assert wait_for(lambda: ctrl.autopilot.rejected_state > 20 and len(feeder.cs) > n0 + 20,
                    10.0, executor)
    refused = feeder.cs[n0 + 5:]
    assert all(m.failsafe_active for m in refused)
    bad = {f for m in refused for f in _nan_fields(m)}
    assert not bad, f'NaN while states are refused: {sorted(bad)}'
    feeder.depth = 5.0
    assert wait_for(lambda: not feeder.cs[-1].failsafe_active, 10.0, executor)
