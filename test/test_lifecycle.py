"""The controller as a managed (lifecycle) node: arming, disarming, bumpless re-arming, and a
healthy start that logs no ERROR.

- In process (always runs): unconfigured -> no command; configure -> inactive: the neutral
  command (``failsafe.delta_s``) and controller_state 'disarmed', /diagnostics OK 'inactive';
  activate -> closed loop; deactivate -> neutral again; activate again -> the first armed
  command continues from the neutral one (no jump, with the rate limit off so that only the
  bumpless transfer can keep it smooth).
- Processes (always runs): plant, then controller, then setpoint, started one after the other
  as a user would: no process logs ERROR and no /diagnostics status of the controller is
  ERROR; before its inputs came it said WARN 'armed, waiting for the first ...'.
- The real ``ros2 lifecycle`` (skips with the reason where ros2cli is absent): get / set
  configure / activate / deactivate / cleanup on a controller started with autostart:=false,
  its /diagnostics following each state.
"""

import subprocess
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import pytest
from rclpy.lifecycle import TransitionCallbackReturn
from rclpy.node import Node
from ros2_cli import executable, require_ros2, ros2, ros2_until, ros_env
from ros_helpers import AUTOPILOT_YAML, params_args, stop_processes, wait_for

from auv_depth_control.controller_node import DepthControllerNode
from auv_depth_control.runtime import CONTROL_QOS
from auv_interfaces.msg import ControllerState, DepthPlaneState, DepthSetpoint, SternPlaneCommand

NEUTRAL = 0.05   # rad, failsafe.delta_s: distinct from the initial 0
# The controller's lifecycle-aware task; configured, the same array also carries its
# '<node>: actuator' task (the actuator monitor), which does not say the lifecycle state.
AUTOPILOT_TASK = 'depth_controller: depth autopilot'


class Vehicle(Node):
    """State (depth 5 m) and setpoint (10 m) at 50 Hz; records commands, states, diagnostics."""

    def __init__(self, context):
        super().__init__('vehicle', context=context)
        self.cmds, self.states, self.diag = [], [], []
        self.state_pub = self.create_publisher(DepthPlaneState, 'state', CONTROL_QOS)
        self.sp_pub = self.create_publisher(DepthSetpoint, 'depth_setpoint', CONTROL_QOS)
        self.create_subscription(SternPlaneCommand, 'delta_s_cmd',
                                 lambda m: self.cmds.append(m.delta_s), CONTROL_QOS)
        self.create_subscription(ControllerState, 'controller_state', self.states.append,
                                 CONTROL_QOS)
        self.create_subscription(DiagnosticArray, '/diagnostics', lambda m: self.diag.extend(
            s for s in m.status if s.name == AUTOPILOT_TASK), 10)
        self.create_timer(0.02, self._tick)

    def _tick(self):
        s = DepthPlaneState()
        s.header.stamp = self.get_clock().now().to_msg()
        s.depth = 5.0
        self.state_pub.publish(s)
        sp = DepthSetpoint()
        sp.header.stamp = s.header.stamp
        sp.depth = 10.0
        self.sp_pub.publish(sp)

    def value(self, status, key):
        return {kv.key: kv.value for kv in status.values}.get(key)


def test_arm_disarm_rearm_bumpless(ros_context, executor):
    """Transitions by the node's own API: what each state publishes, and no jump on re-arm."""
    args = params_args(AUTOPILOT_YAML, overrides=[
        'depth_controller:autostart:=false', f'depth_controller:failsafe.delta_s:={NEUTRAL}',
        'depth_controller:delta_rate_limit:=0.0', 'depth_controller:diagnostics_period:=0.1'])
    veh = Vehicle(ros_context)
    ctrl = DepthControllerNode(context=ros_context, cli_args=args)
    executor.add_node(veh)
    executor.add_node(ctrl)
    # Unconfigured: diagnostics only, no command.
    assert wait_for(lambda: veh.diag, 10.0, executor)
    assert wait_for(lambda: len(veh.diag) >= 3, 10.0, executor)
    assert ctrl.lifecycle_state == 'unconfigured'
    assert veh.cmds == [] and veh.states == []
    assert all(s.level == DiagnosticStatus.WARN and 'unconfigured' in s.message
               and veh.value(s, 'lifecycle_state') == 'unconfigured' for s in veh.diag), \
        [(s.name, s.level, s.message) for s in veh.diag]

    # Inactive: the neutral command and its state, diagnostics OK.
    assert ctrl.trigger_configure() == TransitionCallbackReturn.SUCCESS
    assert wait_for(lambda: len(veh.cmds) >= 25, 10.0, executor), 'no command when inactive'
    assert veh.cmds[-1] == pytest.approx(NEUTRAL, abs=1e-12)
    assert all(m.failsafe_reason == 'disarmed' for m in veh.states), \
        sorted({m.failsafe_reason for m in veh.states})
    n = len(veh.diag)
    assert wait_for(lambda: len(veh.diag) >= n + 2, 10.0, executor)
    last = veh.diag[-1]
    assert last.level == DiagnosticStatus.OK and 'inactive' in last.message, last
    assert veh.value(last, 'lifecycle_state') == 'inactive'

    # Active: the loop drives toward 10 m (nose down: delta_s away from neutral).
    assert ctrl.trigger_activate() == TransitionCallbackReturn.SUCCESS
    k = len(veh.cmds)
    assert wait_for(lambda: len(veh.cmds) > k + 50, 10.0, executor)
    armed = veh.cmds[k:]
    assert abs(armed[-1] - NEUTRAL) > 0.01, armed[-5:]
    assert not veh.states[-1].failsafe_active
    # One sign convention: both errors are reference minus measured (the state's pitch is 0).
    m = veh.states[-1]
    assert m.pitch_error == pytest.approx(m.pitch_reference) and m.pitch_reference != 0.0
    assert m.depth_error > 0.0   # setpoint 10 m below a vehicle at 5 m
    n = len(veh.diag)
    assert wait_for(lambda: len(veh.diag) >= n + 2, 10.0, executor)
    assert veh.value(veh.diag[-1], 'lifecycle_state') == 'active'
    assert veh.diag[-1].level != DiagnosticStatus.ERROR

    # Deactivate: back to neutral (the rate limit is off: at once).
    assert ctrl.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
    k = len(veh.cmds)
    assert wait_for(lambda: len(veh.cmds) > k + 25, 10.0, executor)
    assert veh.cmds[-1] == pytest.approx(NEUTRAL, abs=1e-12)
    assert ctrl.lifecycle_state == 'inactive'

    # Re-activate: bumpless, the first armed commands continue from the neutral one.
    k = len(veh.cmds)
    assert ctrl.trigger_activate() == TransitionCallbackReturn.SUCCESS
    assert wait_for(lambda: len(veh.cmds) > k + 50, 10.0, executor)
    rearmed = veh.cmds[k:]
    steps = [abs(b - a) for a, b in zip(rearmed, rearmed[1:])]
    assert abs(rearmed[0] - NEUTRAL) < 0.02, rearmed[:3]
    assert max(steps) < 0.02, max(steps)   # no jump (the unlimited loop alone would jump)
    assert abs(rearmed[-1] - NEUTRAL) > 0.01   # and it does control

    # Cleanup: back to unconfigured, commands stop, the subscriptions (and the source probe
    # that counts their writers) go.
    probe = ctrl.source_probe
    inputs = ('/state', '/depth_setpoint')
    assert probe is not None and sum(s.topic_name.endswith(inputs)
                                     for s in ctrl.subscriptions) >= 2
    assert ctrl.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
    assert ctrl.trigger_cleanup() == TransitionCallbackReturn.SUCCESS
    assert ctrl.lifecycle_state == 'unconfigured'
    assert ctrl.source_probe is None and ctrl.supervisor is None
    assert not any(s.topic_name.endswith(inputs) for s in ctrl.subscriptions)
    executor.spin_once(timeout_sec=0.2)
    k = len(veh.cmds)
    n = len(veh.diag)
    assert wait_for(lambda: len(veh.diag) >= n + 3, 10.0, executor)
    assert len(veh.cmds) - k <= 2   # at most what was in flight
    assert veh.value(veh.diag[-1], 'lifecycle_state') == 'unconfigured'

    # Configure again: a new control law, monitor and probe; commands resume (disarmed).
    assert ctrl.trigger_configure() == TransitionCallbackReturn.SUCCESS
    assert ctrl.source_probe is not None and ctrl.source_probe is not probe
    k = len(veh.cmds)
    assert wait_for(lambda: len(veh.cmds) > k + 10, 10.0, executor)
    assert veh.cmds[-1] == pytest.approx(NEUTRAL, abs=1e-12)
    assert ctrl.trigger_cleanup() == TransitionCallbackReturn.SUCCESS


def test_configure_refuses_a_bad_parameter_set(ros_context, executor):
    """A change made while unconfigured is checked at configure like a file at start."""
    args = params_args(AUTOPILOT_YAML, overrides=['depth_controller:autostart:=false'])
    ctrl = DepthControllerNode(context=ros_context, cli_args=args)
    executor.add_node(ctrl)
    # A value the on-set check refuses never gets in, so configure sees valid values only.
    from rclpy.parameter import Parameter
    r = ctrl.set_parameters([Parameter('delta_limit', Parameter.Type.DOUBLE, -1.0)])[0]
    assert not r.successful
    assert ctrl.trigger_configure() == TransitionCallbackReturn.SUCCESS
    assert ctrl.autopilot.ctrl.config.delta_limit == 0.4


class DiagProbe(Node):
    def __init__(self, context):
        super().__init__('diag_probe', context=context)
        self.diag, self.all = [], []   # the autopilot task; every task of the controller
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on, 10)

    def _on(self, m):
        mine = [s for s in m.status if s.name.startswith('depth_controller')]
        self.all.extend(mine)
        self.diag.extend(s for s in mine if s.name == AUTOPILOT_TASK)


def test_healthy_start_logs_no_error(ros_context, executor, domain_id, tmp_path):
    """plant, then controller, then setpoint (wall clock, a second apart each): no ERROR
    line in any log, no ERROR status; the controller said it was waiting, then controlled."""
    env = ros_env(domain_id)
    probe = DiagProbe(ros_context)
    executor.add_node(probe)
    args = params_args(AUTOPILOT_YAML, overrides=['depth_controller:diagnostics_period:=0.1'])
    procs, logs = [], {}

    def start(pkg, exe):
        logs[exe] = tmp_path / f'{exe}.log'
        procs.append(subprocess.Popen([executable(pkg, exe)] + args, env=env,
                                      stdout=open(logs[exe], 'w'), stderr=subprocess.STDOUT))

    try:
        start('auv_plant_sim', 'plant_sim')
        # The plant waits longer than its command timeout (0.5 s) for a command.
        t0 = time.monotonic()
        wait_for(lambda: time.monotonic() - t0 > 1.0, 2.0, executor)
        start('auv_depth_control', 'depth_controller')
        assert wait_for(lambda: any('waiting' in s.message for s in probe.diag), 30.0,
                        executor), 'the controller never reported waiting for its inputs'
        start('auv_depth_control', 'setpoint')
        assert wait_for(lambda: probe.diag and probe.diag[-1].level == DiagnosticStatus.OK
                        and probe.diag[-1].message == 'ok', 30.0, executor), \
            [s.message for s in probe.diag[-3:]]
        n = len(probe.diag)
        assert wait_for(lambda: len(probe.diag) > n + 10, 10.0, executor)
    finally:
        stop_processes(procs)
    text = {k: v.read_text() for k, v in logs.items()}
    for exe, t in text.items():
        assert '[ERROR]' not in t, f'{exe}:\n{t}'
    assert 'no command yet' in text['plant_sim'], text['plant_sim']
    assert not [(s.name, s.message) for s in probe.all if s.level == DiagnosticStatus.ERROR]
    first = probe.diag[0]
    assert first.level in (DiagnosticStatus.OK, DiagnosticStatus.WARN), first


def test_ros2_lifecycle_cli(ros_context, executor, domain_id, tmp_path):
    """The real `ros2 lifecycle` drives a controller started with autostart:=false."""
    require_ros2('lifecycle')
    env = ros_env(domain_id)
    probe = DiagProbe(ros_context)
    executor.add_node(probe)
    # No inputs here: first_input_timeout 0 keeps 'waiting' a WARN however slow the CLI is.
    args = params_args(AUTOPILOT_YAML, overrides=['depth_controller:autostart:=false',
                                                  'depth_controller:first_input_timeout:=0.0',
                                                  'depth_controller:diagnostics_period:=0.1'])
    log = tmp_path / 'controller.log'
    proc = subprocess.Popen([executable('auv_depth_control', 'depth_controller')] + args,
                            env=env, stdout=open(log, 'w'), stderr=subprocess.STDOUT)

    def diag_state():
        return {kv.key: kv.value for kv in probe.diag[-1].values}.get('lifecycle_state') \
            if probe.diag else None

    try:
        out = ros2_until(['lifecycle', 'get', '/depth_controller'], env,
                         lambda o: 'unconfigured' in o)
        assert 'unconfigured [1]' in out, out
        for transition, state in (('configure', 'inactive'), ('activate', 'active'),
                                  ('deactivate', 'inactive'), ('cleanup', 'unconfigured')):
            rc, out = ros2(['lifecycle', 'set', '/depth_controller', transition], env)
            assert rc == 0 and 'Transitioning successful' in out, (transition, out)
            if transition in ('configure', 'activate'):
                # `get` reads both states the CLI has not shown yet (each call is a process of
                # about 3 s); every state is checked from the node's diagnostics below.
                rc, out = ros2(['lifecycle', 'get', '/depth_controller'], env)
                assert out.split()[0] == state, (transition, out)
            assert wait_for(lambda s=state: diag_state() == s, 10.0, executor), \
                (state, diag_state())
        rc, out = ros2(['lifecycle', 'set', '/depth_controller', 'activate'], env)
        assert 'Transitioning successful' not in out   # not from unconfigured
    finally:
        stop_processes([proc])
    assert '[ERROR]' not in log.read_text(), log.read_text()
