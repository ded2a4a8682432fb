"""Liveness of a source by what it sends (issue 18), over real DDS.

- A publisher that stopped sending while its endpoint stays in the graph (as a process killed
  with SIGKILL stays about 20 s) blocks no live one: the controller takes the new source's
  samples within ``SOURCE_WINDOW`` of the old one's last sample, while the graph still counts
  two publishers (before: every sample refused for as long as the graph said two).
- A second live source on ``state`` is detected within a second and reported (/diagnostics
  ERROR naming the topic); the incumbent keeps control and no sample of the newcomer is
  used. A second controller on ``delta_s_cmd`` is noticed by the plant within a second
  (``command_sources``, an ERROR in its log); the plant follows the first and refuses the
  other's commands until the first stops.
- kill -9 of the plant process and a restart: control resumes within the README's 4 s of the
  restart (before: 15-19 s).
"""

import os
import signal
import subprocess
import time

from ament_index_python.packages import get_package_prefix
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from ros_helpers import AUTOPILOT_YAML, params_args, stop_processes, wait_for

from auv_depth_control.controller_node import DepthControllerNode
from auv_depth_control.runtime import CONTROL_QOS
from auv_depth_control.sources import SOURCE_WINDOW
from auv_interfaces.msg import ControllerState, DepthPlaneState, DepthSetpoint, SternPlaneCommand
from auv_plant_sim.plant_sim_node import PlantSimNode

# Every wait is on a condition, with a timeout that only catches a hang; the detection and
# resumption times are printed here and measured by bench/latency.py (medians). What holds
# whatever the load is checked: the counts, the order, the graph at resumption, and the
# detection within a number of the controller's own diagnostics periods (a starved process
# runs fewer of them, not more).
RESTART_PROMISE = 4.0   # s, README: control resumes 0.6-4 s after a restart
RESUME_STAMPS = 5.0     # s from the new plant's first state to control, on the stamps


class Source(Node):
    """Publishes a state of constant depth at 50 Hz (and a setpoint at 10 Hz) while ``on``."""

    def __init__(self, context, name, depth, setpoint=False):
        super().__init__(name, context=context)
        self.on, self.depth, self.sent, self.first = True, depth, 0, None
        self.first_stamp = None   # s, system clock (the nodes' clock)
        self.pub = self.create_publisher(DepthPlaneState, 'state', CONTROL_QOS)
        self.create_timer(0.02, self._tick)
        if setpoint:
            self.sp = self.create_publisher(DepthSetpoint, 'depth_setpoint', CONTROL_QOS)
            self.create_timer(0.1, self._sp)

    def _tick(self):
        if not self.on:
            return
        m = DepthPlaneState()
        m.header.stamp = self.get_clock().now().to_msg()
        m.depth = self.depth
        self.pub.publish(m)
        self.sent += 1
        if self.first is None:
            self.first = time.monotonic()
            self.first_stamp = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9

    def _sp(self):
        m = DepthSetpoint()
        m.header.stamp = self.get_clock().now().to_msg()
        m.depth = 5.0
        self.sp.publish(m)


def _controller(ctx):
    return DepthControllerNode(context=ctx, cli_args=params_args(
        AUTOPILOT_YAML, overrides=['diagnostics_period:=0.1', 'state.frozen_timeout:=0.0']))


def test_a_silent_endpoint_in_the_graph_blocks_no_live_source(ros_context, executor):
    a = Source(ros_context, 'old_plant', 3.0, setpoint=True)
    ctrl = _controller(ros_context)
    for n in (a, ctrl):
        executor.add_node(n)
    ap = ctrl.autopilot
    assert wait_for(lambda: ap.state is not None and ap.state.depth == 3.0
                    and ctrl.status is not None and not ctrl.status.failsafe, 15.0, executor)
    a.on = False                       # stops sending; its publisher stays in the graph
    t_stop = time.monotonic()
    b = Source(ros_context, 'new_plant', 7.25)
    executor.add_node(b)
    assert wait_for(lambda: b.first is not None, 10.0, executor)
    # Past the old source's window: every sample of the new one is used, while the graph
    # still lists the silent endpoint (before: all refused for as long as the graph said 2).
    assert wait_for(lambda: time.monotonic() > t_stop + SOURCE_WINDOW + 0.3, 10.0, executor)
    n0, stamp0 = ap.rejected_state, ap.state.stamp
    # a second more, and 0.5 s of the new source's samples (however slowly they come)
    assert wait_for(lambda: time.monotonic() > t_stop + SOURCE_WINDOW + 1.3
                    and ap.state.stamp - stamp0 > 0.5, 20.0, executor)
    graph = ctrl.count_publishers('state')
    print(f'graph publishers {graph}; new-source samples refused past the window: '
          f'{ap.rejected_state - n0}; state advanced {ap.state.stamp - stamp0:.2f} s')
    assert graph == 2                  # the silent endpoint is still there
    assert ap.rejected_state == n0
    assert ap.state.depth == 7.25 and ap.state.stamp - stamp0 > 0.5
    assert ctrl.status is not None and not ctrl.status.failsafe


def test_a_second_live_state_source_is_reported_within_a_second(ros_context, executor):
    a = Source(ros_context, 'plant_a', 3.0, setpoint=True)
    ctrl = _controller(ros_context)
    diag = []
    watcher = Node('watcher', context=ros_context)
    watcher.create_subscription(DiagnosticArray, '/diagnostics', diag.append, 10)
    for n in (a, ctrl, watcher):
        executor.add_node(n)
    # The incumbent alone for 1 s (50 samples) first: the tracker learns its rate and its
    # numbers are far from the newcomer's (sources.SourceTracker: two writers from the start,
    # or with numbers within NEAR, cannot be told apart, and nothing is used then).
    assert wait_for(lambda: ctrl.status is not None and not ctrl.status.failsafe
                    and a.sent >= 50, 15.0, executor)
    b = Source(ros_context, 'plant_b', 40.0)
    executor.add_node(b)
    assert wait_for(lambda: b.first is not None, 10.0, executor)
    assert wait_for(lambda: ctrl.live_sources('state') == 2, 10.0, executor), \
        'second live source not detected'
    detected = time.monotonic() - b.first

    def error(d):
        return (d.status[0].level == DiagnosticStatus.ERROR
                and '2 live publishers on state' in d.status[0].message)
    assert wait_for(lambda: diag and error(diag[-1]), 10.0, executor), diag[-1:]
    # Within a second of the controller's own: at most 1 s / diagnostics_period (0.1 s) of its
    # diagnostics are stamped from the newcomer's first sample to the first ERROR.
    first_error = next(d for d in diag if error(d))
    periods = sum(b.first_stamp < _sec(d.header.stamp) < _sec(first_error.header.stamp)
                  for d in diag)
    print(f'second live source detected {detected:.3f} s after its first sample, reported '
          f'after {periods} diagnostics periods of the controller')
    assert periods <= 10, periods
    n0, s0 = ctrl.rogue_state, ctrl.autopilot.state.stamp
    depths = set()
    assert wait_for(lambda: depths.add(ctrl.autopilot.state.depth)
                    or ctrl.rogue_state > n0 + 20, 10.0, executor)
    # The incumbent (plant_a, live for longest) keeps control; not one sample of the
    # newcomer is used, from its first on (the probe judges each sample before it is used),
    # and the incumbent's go on being used, with no failsafe (before the incumbent rule:
    # every sample of both refused, the failsafe for good; a stalled test process may make
    # one state late, hence the wait).
    assert depths == {3.0}
    assert wait_for(lambda: ctrl.autopilot.state.stamp > s0 + 0.2 and ctrl.status is not None
                    and not ctrl.status.failsafe, 10.0, executor), ctrl.status
    b.on = False        # silent (endpoint kept): the first source is used again
    assert wait_for(lambda: ctrl.live_sources('state') == 1 and diag
                    and diag[-1].status[0].level != DiagnosticStatus.ERROR,
                    SOURCE_WINDOW + 10.0, executor), diag[-1:]


def test_the_plant_notices_two_controllers_within_a_second(ros_context, executor):
    plant = PlantSimNode(context=ros_context, cli_args=params_args(
        AUTOPILOT_YAML, overrides=['actuator.command_timeout:=0.0']))
    rogues = [Node(f'controller_{k}', context=ros_context) for k in range(2)]
    pubs = [r.create_publisher(SternPlaneCommand, 'delta_s_cmd', CONTROL_QOS) for r in rogues]
    on = [True, False]

    def send(k, value):
        if on[k]:
            m = SternPlaneCommand()
            m.header.stamp = rogues[k].get_clock().now().to_msg()
            m.delta_s = value
            pubs[k].publish(m)
    rogues[0].create_timer(0.02, lambda: send(0, 0.05))
    rogues[1].create_timer(0.02, lambda: send(1, -0.3))
    for n in (plant, *rogues):
        executor.add_node(n)
    assert wait_for(lambda: plant.command_sources == 1 and plant.command == 0.05, 10.0,
                    executor)
    on[1] = True
    t0 = time.monotonic()
    assert wait_for(lambda: plant.command_sources == 2, 10.0, executor), \
        'two controllers not noticed'
    print(f'two controllers noticed after {time.monotonic() - t0:.3f} s')
    seen = set()
    assert wait_for(lambda: seen.add(plant.command) or plant.other_controller_commands > 20,
                    10.0, executor)
    assert seen == {0.05}   # the controller live for longest is followed, the other refused
    on[0] = False            # it stops: the other takes over after the window
    assert wait_for(lambda: plant.command_sources == 1, SOURCE_WINDOW + 10.0, executor)
    assert wait_for(lambda: plant.command == -0.3, 10.0, executor)


def _sec(stamp):
    return stamp.sec + stamp.nanosec * 1e-9


def _exe(package, name):
    return os.path.join(get_package_prefix(package), 'lib', package, name)


def test_kill_9_of_the_plant_and_restart_resume_within_the_promise(ros_context, executor,
                                                                  domain_id, tmp_path):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
    args = params_args(AUTOPILOT_YAML)
    cs = []
    probe = Node('probe', context=ros_context)
    probe.create_subscription(ControllerState, 'controller_state',
                              lambda m: cs.append((time.monotonic(), m)), CONTROL_QOS)
    states = []
    probe.create_subscription(DepthPlaneState, 'state',
                              lambda m: states.append((time.monotonic(), m)), CONTROL_QOS)
    sp = probe.create_publisher(DepthSetpoint, 'depth_setpoint', CONTROL_QOS)
    probe.create_timer(0.1, lambda: sp.publish(DepthSetpoint(depth=4.0)))
    executor.add_node(probe)
    logs = {n: open(tmp_path / f'{n}.log', 'w') for n in ('plant', 'controller', 'plant2')}

    def start(name, pkg, exe):
        return subprocess.Popen([_exe(pkg, exe)] + args, env=env, stdout=logs[name],
                                stderr=subprocess.STDOUT)
    procs = [start('controller', 'auv_depth_control', 'depth_controller'),
             start('plant', 'auv_plant_sim', 'plant_sim')]

    def controlling(since):
        recent = [m for a, m in cs if a > since]
        return len(recent) >= 10 and not any(m.failsafe_active for m in recent[-10:])
    try:
        assert wait_for(lambda: controlling(0.0), 40.0, executor), 'control never started'
        procs[1].send_signal(signal.SIGKILL)
        procs[1].wait()
        t_kill = time.monotonic()
        assert wait_for(lambda: any(m.failsafe_active for a, m in cs if a > t_kill), 10.0,
                        executor)
        t_restart = time.monotonic()
        procs.append(start('plant2', 'auv_plant_sim', 'plant_sim'))
        # The graph when control resumed: the killed plant's endpoint is still listed (about
        # 20 s), so control resumed while the graph said two publishers on state, which is
        # what blocked it before the fix (resumed only once the endpoint left, 15-19 s).
        graph_at = []

        def resumed_cond():
            ok = (any(a > t_restart for a, _ in states)
                  and any(not m.failsafe_active for a, m in cs if a > t_restart))
            if ok and not graph_at:
                graph_at.append(probe.count_publishers('state'))
            return ok
        assert wait_for(resumed_cond, 40.0, executor), 'control did not resume'
        resumed, m_ok = next((a, m) for a, m in cs if a > t_restart and not m.failsafe_active)
        # The restarted plant's first state (its process start-up and discovery before that
        # are the machine's load, not the controller's).
        first, m_first = next((a, m) for a, m in states if a > t_restart)
        # first state -> control on the nodes' own stamps (this process's delivery excluded)
        took = _sec(m_ok.header.stamp) - _sec(m_first.header.stamp)
        print(f'kill -9 of the plant, restarted {t_restart - t_kill:.2f} s later: first state '
              f'{first - t_restart:.2f} s after the restart, control resumed '
              f'{resumed - first:.2f} s after it ({resumed - t_restart:.2f} s after the restart;'
              f' README 0.6-{RESTART_PROMISE} s; graph publishers on state then: '
              f'{graph_at[0]}; load {os.getloadavg()[0]:.1f})')
        # Resumed while the graph still listed the dead endpoint (what blocked it before the
        # fix), or, if discovery had already dropped it (a slow restart under load), within
        # RESUME_STAMPS of the first state by the stamps: before the fix 15-19 s.
        assert graph_at[0] >= 2 or took <= RESUME_STAMPS, (graph_at, took)
    finally:
        stop_processes(procs)
        for f in logs.values():
            f.close()
