"""Reliability of the controller node under hostile inputs (issue 10), each over real DDS with
the node in its own process started from the path `ros2 run` uses:

- flood: a 10 kHz flood of duplicate-stamp state samples for 3 s never stops the control loop
  nor the watchdog. The good 50 Hz state stops when the flood starts: from then on the timer
  trigger steps at 50 Hz (the failsafe once the state is stale), the event trigger's watchdog
  sends the failsafe every 50 ms once the state is stale (``watchdog.timeout`` 0.5 s). Measured:
  the largest gap between the stamps of two commands from flood start + 0.7 s to its end
  (before the fix: 1.1-2.6 s, rclpy's throttled logging of each rejected sample cost 0.9 ms
  and the EventsExecutor's timers waited behind the backlog).
- parameter storm: random set_parameters keep neither the loop nor the node from running;
  a parameter change runs an overdue control step first; a huge array is refused before any
  of its entries is read.
- future stamp: one sample stamped an hour ahead never locks the sensor out (rejected by
  ``state.max_future``; with that check off, it is used and so is the next good sample).
- time going back: the plant restarted at t = 0 in simulation-time lockstep; the controller
  re-initialises and the new run goes on.
- ``use_sim_time`` at run time is refused; a loop whose clock stopped is an ERROR in
  /diagnostics (judged on the steady clock from the controller's own output).
"""

import os
import subprocess
import sys
import threading
import time

from ament_index_python.packages import get_package_prefix
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from ros_helpers import (
    AUTOPILOT_YAML,
    LOCKSTEP_YAML,
    params_args,
    REPO,
    wait_for,
    wait_while_progressing,
)
from rosgraph_msgs.msg import Clock

from auv_depth_control.controller_node import DepthControllerNode
from auv_depth_control.runtime import (
    CONTROL_QOS,
    Periodic,
    sec_to_stamp,
    stamp_to_sec,
    Throttle,
)
from auv_depth_control.setpoint_node import SetpointNode
from auv_interfaces.msg import DepthPlaneState, DepthSetpoint, SternPlaneCommand
from auv_plant_sim.plant_sim_node import PlantSimNode

# One `timing` test here (the flood, see there; scripts/test.sh runs it alone). In the others
# every wait is on a condition, with a timeout that only catches a hang; the fixes are checked
# by counts and order, gaps on the controller's own stamps; the latencies are measured by
# bench/latency.py.

FLOOD_RATE = 10000.0   # Hz
FLOOD_TIME = 3.0       # s
# s between two command stamps under the flood (50 Hz loop: 20 ms nominal): the watchdog
# timeout, where a consumer's watchdog would trip
MAX_GAP = 0.5
STORM = 300            # requests of the parameter storm
# s between two command stamps under it: the loop stopped (a hang or a deadlock). The fix's own
# figure (0.13 s gaps before it, 75 ms after) is a latency: the next test checks the fix by the
# order of events, bench/latency.py measures the gap (0.64 s seen here at load 13).
STORM_STALL = 2.0


def executable(package, name):
    return os.path.join(get_package_prefix(package), 'lib', package, name)


class Probe(Node):
    """Feeds a plausible 50 Hz state and a 10 Hz setpoint; records command arrival times."""

    def __init__(self, context, **kwargs):
        super().__init__('probe', context=context, **kwargs)
        self.cmd_times = []
        self.cmd_stamps = []   # the controller's clock at each step (header.stamp), s
        self.state_on = True
        self.depth = 5.0
        self.clock_on = False
        self.diag = []
        self.clock_pub = self.create_publisher(Clock, '/clock', 10)
        self.create_subscription(DiagnosticArray, '/diagnostics', self.diag.append, 10)
        self.state_pub = self.create_publisher(DepthPlaneState, 'state', CONTROL_QOS)
        self.sp_pub = self.create_publisher(DepthSetpoint, 'depth_setpoint', CONTROL_QOS)
        self.create_subscription(SternPlaneCommand, 'delta_s_cmd', self._on_cmd, CONTROL_QOS)
        self.create_timer(0.02, self._state)
        self.sp_timer = self.create_timer(0.1, self._setpoint)

    def _on_cmd(self, m):
        self.cmd_times.append(time.monotonic())
        self.cmd_stamps.append(stamp_to_sec(m.header.stamp))

    def _state(self):
        if not self.state_on:
            return
        self.publish_state(self.get_clock().now().to_msg())

    def publish_state(self, stamp):
        if self.clock_on:
            self.clock_pub.publish(Clock(clock=stamp))
        m = DepthPlaneState()
        m.header.stamp = stamp
        m.depth = self.depth
        self.depth += 1e-3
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


# The one wall-clock bound left in the suite (scripts/test.sh runs it alone, after the rest, one
# rerun): the fix is told from the load only by the gap's size (1.1-2.8 s before it; 0.69 s
# seen on the stamps at load 13 beside the whole suite of another session).
@pytest.mark.timing
@pytest.mark.flaky(reruns=1)
@pytest.mark.parametrize('trigger', ['timer', 'event'])
def test_flood_of_duplicate_stamps_keeps_the_loop_running(ros_context, executor, domain_id,
                                                          tmp_path, trigger):
    """10 kHz of duplicate-stamp state samples for 3 s: the command stream never stops for
    MAX_GAP or more (before the fix: 1.1-2.8 s with no command at all). The gaps are between
    the commands' stamps, the controller's own clock at each step: what this process's
    delivery adds under load does not count. The largest gap is printed (20-60 ms idle)."""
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
            (time.time(), line) for line in flood.stdout), daemon=True)
        reader.start()
        assert wait_for(lambda: lines, 30.0, executor), 'flood did not start'
        w_start = lines[0][0]
        probe.state_on = False
        t0 = time.monotonic()
        while flood.poll() is None and time.monotonic() - t0 < 60.0:   # catches a hang only
            executor.spin_once(timeout_sec=0.01)
        reader.join(5.0)
        w_end = lines[-1][0]
        sent = int(lines[-1][1].split()[0])
        # every command the controller stamped up to the flood's end has arrived
        assert wait_for(lambda: probe.cmd_stamps and probe.cmd_stamps[-1] > w_end, 30.0,
                        executor), 'no command after the flood'
        stamps = [t for t in probe.cmd_stamps if w_start + 0.7 <= t <= w_end]
        gaps = [b - a for a, b in zip([w_start + 0.7] + stamps, stamps + [w_end])]
        gap = max(gaps)
        print(f'trigger {trigger}: {sent} duplicate samples sent in {FLOOD_TIME} s, '
              f'{len(stamps)} commands in {w_end - w_start - 0.7:.2f} s, '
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


@pytest.mark.parametrize('max_future', [0.5, 0.0])
def test_one_future_stamp_never_locks_the_sensor_out(ros_context, executor, max_future):
    """A sample stamped an hour ahead: the next good sample is accepted (before the fix: every
    later sample refused for the hour; the 10 s waits only catch that lock-out, the recovery
    time is printed here and measured in bench/latency.py). With ``state.max_future`` on it is
    rejected; off, it is accepted and the next good sample too (no time jump)."""
    probe = Probe(ros_context)
    ctrl = DepthControllerNode(context=ros_context, cli_args=params_args(
        AUTOPILOT_YAML, overrides=[f'state.max_future:={max_future}']))
    for n in (probe, ctrl):
        executor.add_node(n)
    ap = ctrl.autopilot
    assert wait_for(lambda: ap.has_state and ap.has_setpoint, 10.0, executor)
    now = probe.get_clock().now().nanoseconds * 1e-9
    probe.publish_state(sec_to_stamp(now + 3600.0))
    t_bad = time.monotonic()
    ahead = now + 3600.0
    assert wait_for(lambda: ap.rejected_state >= 1 or ap.state.stamp >= ahead, 10.0, executor)
    assert wait_for(lambda: ap.state.stamp < now + 1.0 and ap.state.stamp > now, 10.0,
                    executor), 'sensor locked out by one future stamp'
    recovered = time.monotonic() - t_bad
    print(f'max_future {max_future}: next good sample accepted {recovered * 1e3:.0f} ms after'
          ' the future stamp')
    # Refused with the check on; used with it off, without locking the good samples out
    # (the order is judged against stamps not ahead of the node's clock): no time jump.
    assert ap.time_jumps == 0
    assert (ap.rejected_state >= 1) == (max_future > 0.0)
    stamp0 = ap.state.stamp
    assert wait_for(lambda: ap.state.stamp > stamp0 + 0.5, 10.0, executor), 'no later samples'


def test_restarted_simulation_is_followed(ros_context, executor):
    """Lockstep: run the plant to t = 3 s, destroy it, start a new one (its clock restarts at
    0): the controller re-initialises and the new run reaches t = 3 s (before the fix it refused
    every new state: the new plant waited for ever for its first command)."""
    over = ['plant_sim:sim.duration:=3.0', 'plant_sim:sim.lockstep_timeout:=0.2']
    args = params_args(AUTOPILOT_YAML, LOCKSTEP_YAML, overrides=over)
    sp = SetpointNode(context=ros_context, cli_args=args)
    ctrl = DepthControllerNode(context=ros_context, cli_args=args)
    plant = PlantSimNode(context=ros_context, cli_args=args)
    for n in (sp, ctrl, plant):
        executor.add_node(n)
    # No bound on the runs' wall time (a loaded machine makes them slow, not wrong): 30 s
    # without a simulated step fails.
    assert wait_while_progressing(lambda: plant.done, lambda: plant.plant.t, 30.0, executor), \
        'first run stalled'
    executor.remove_node(plant)
    plant.destroy_node()
    plant = PlantSimNode(context=ros_context, cli_args=args)
    executor.add_node(plant)
    t0 = time.monotonic()
    assert wait_for(lambda: plant.commands_received > 0, 10.0, executor), \
        'the controller never answered the restarted plant'
    first = time.monotonic() - t0
    assert wait_while_progressing(lambda: plant.done, lambda: plant.plant.t, 30.0, executor), \
        'second run stalled'
    print(f'restarted plant: first command after {first:.2f} s (discovery included), '
          f'time jumps seen {ctrl.autopilot.time_jumps}')
    assert ctrl.autopilot.time_jumps == 1
    assert plant.commands_received >= 150


def test_use_sim_time_at_run_time_is_refused(ros_context, executor):
    """Switching the clock of a running controller would stop its timer: refused."""
    probe = Probe(ros_context)
    ctrl = DepthControllerNode(context=ros_context, cli_args=params_args(AUTOPILOT_YAML))
    for n in (probe, ctrl):
        executor.add_node(n)
    assert wait_for(lambda: len(probe.cmd_times) > 10, 10.0, executor)
    res = ctrl.set_parameters([Parameter('use_sim_time', value=True)])[0]
    assert not res.successful and 'use_sim_time' in res.reason
    n0 = len(probe.cmd_times)
    assert wait_for(lambda: len(probe.cmd_times) > n0 + 10, 10.0, executor), 'loop stopped'


def test_a_stopped_loop_is_an_error_in_diagnostics(ros_context, executor):
    """Simulation time that stops (no more /clock) while the state keeps coming: the timer
    loop stops; /diagnostics says ERROR 'no command sent' (before the fix: OK 'ok' for ever;
    the 10 s wait only catches that; the time is printed, about the watchdog timeout plus two
    diagnostics periods)."""
    probe = Probe(ros_context, parameter_overrides=[Parameter('use_sim_time', value=True)])
    probe.clock_on = True
    ctrl = DepthControllerNode(context=ros_context, cli_args=params_args(
        AUTOPILOT_YAML, overrides=['use_sim_time:=true', 'diagnostics_period:=0.1']))
    for n in (probe, ctrl):
        executor.add_node(n)
    # The probe's own clock follows /clock: drive it from wall time until the loop runs.
    t_sim = [1.0]

    def tick():
        t_sim[0] += 0.02
        probe.publish_state(sec_to_stamp(t_sim[0]))
    probe.state_on = False
    timer = probe.create_timer(0.02, tick, clock=Clock_steady())
    assert wait_for(lambda: len(probe.cmd_times) > 10, 10.0, executor), 'no control'
    # The probe's state carries no speed: the controlling level is WARN, saying so (exactly
    # that, not an ERROR nor another warning).
    assert wait_for(lambda: _level(probe) == DiagnosticStatus.WARN and probe.diag[-1].status[0]
                    .message.startswith('no speed in the state'), 5.0, executor), \
        probe.diag[-1:]
    probe.clock_on = False      # time stops; the (stale-stamped) state keeps coming
    t_stop = time.monotonic()
    assert wait_for(lambda: _level(probe) == DiagnosticStatus.ERROR, 10.0, executor), \
        'diagnostics still OK with no command'
    print(f'stopped loop reported after {time.monotonic() - t_stop:.2f} s: '
          f'{probe.diag[-1].status[0].message}')
    assert 'no command sent' in probe.diag[-1].status[0].message
    probe.destroy_timer(timer)


def Clock_steady():
    from rclpy.clock import Clock as RosClock
    from rclpy.clock import ClockType
    return RosClock(clock_type=ClockType.STEADY_TIME)


def _level(probe):
    return probe.diag[-1].status[0].level if probe.diag else None


def test_a_second_source_on_state_is_an_error_and_never_used(ros_context, executor):
    """A second publisher with other data on ``state``: /diagnostics says ERROR 'publishers on
    state' (about 0.5 s, printed; bench/latency.py measures the detection time); the incumbent
    (the probe, live for longest) keeps control and no sample of the newcomer is used (before
    the first fix: the depth jumped between the sources 54 times in 10 s; before the
    incumbent rule: every sample of both refused, the failsafe); once it is gone, the ERROR
    goes."""
    probe = Probe(ros_context)
    ctrl = DepthControllerNode(context=ros_context, cli_args=params_args(
        AUTOPILOT_YAML, overrides=['diagnostics_period:=0.1']))
    for n in (probe, ctrl):
        executor.add_node(n)
    ap = ctrl.autopilot
    # The incumbent alone for about 0.2 s first. Under load a sample of the newcomer was
    # once used here: the whole process stalled past the source window, and the first writer
    # to speak afterwards became the only live one (sources.SourceTracker now remembers a
    # silent writer: test_sources_flood's silence cases).
    assert wait_for(lambda: len(probe.cmd_times) > 10, 10.0, executor)
    rogue = Node('rogue', context=ros_context)
    pub = rogue.create_publisher(DepthPlaneState, 'state', CONTROL_QOS)

    def lie():
        m = DepthPlaneState()
        m.header.stamp = rogue.get_clock().now().to_msg()
        m.depth = 50.0
        pub.publish(m)
    rogue.create_timer(0.02, lie)
    executor.add_node(rogue)
    t0 = time.monotonic()
    assert wait_for(lambda: _level(probe) == DiagnosticStatus.ERROR
                    and 'publishers on state' in probe.diag[-1].status[0].message, 10.0,
                    executor), probe.diag[-1:]
    print(f'two sources reported after {time.monotonic() - t0:.2f} s: '
          f'{probe.diag[-1].status[0].message}')
    n0, s0 = ctrl.rogue_state, ap.state.stamp
    # For 1 s and until 40 more samples are refused, none of the newcomer's is used: the
    # count is waited for, not expected within the second (a starved test process
    # publishes fewer samples a second: slow, not wrong).
    t1 = time.monotonic()
    while (ctrl.rogue_state <= n0 + 40 or time.monotonic() - t1 < 1.0) \
            and time.monotonic() - t1 < 30.0:
        executor.spin_once(timeout_sec=0.01)
        assert ap.state.depth != 50.0, 'a sample of the newcomer was used'
    assert ctrl.rogue_state > n0 + 40, (ctrl.rogue_state, n0)
    assert ap.state.stamp > s0   # the incumbent's samples went on being used
    executor.remove_node(rogue)
    rogue.destroy_node()
    # The probe's state carries no speed: the controlling level is WARN, saying so (exactly
    # that, not an ERROR nor another warning).
    assert wait_for(lambda: _level(probe) == DiagnosticStatus.WARN and probe.diag[-1].status[0]
                    .message.startswith('no speed in the state'), 10.0, executor), \
        probe.diag[-1:]


def test_parameter_storm_keeps_the_loop_running(ros_context, executor, domain_id, tmp_path):
    """STORM random set_parameters (types, shapes, values), 4 in flight, on a controller in its
    own process: every request is answered, the node lives on, and its control loop steps
    through the storm: no gap of STORM_STALL between the stamps of two commands (the
    controller's own clock at each step, whatever this process's delivery delays). The fix
    itself (the parameter callbacks run the overdue control step first: 0.13 s gaps before it
    here, 75 ms after) is checked without a clock bound by the next test; the storm's largest
    gap against a window without the storm is measured by bench/latency.py. A 1e6-element
    array is not in this storm: rclpy converts it (about 0.3 s in the generated message
    setters) before any callback of the node can refuse it; see test_a_huge_array_... for the
    node's part."""
    env = _env(domain_id)
    log = open(tmp_path / 'controller.log', 'w')
    ctrl = subprocess.Popen(
        [executable('auv_depth_control', 'depth_controller'), *params_args(AUTOPILOT_YAML)],
        env=env, stdout=log, stderr=subprocess.STDOUT)
    try:
        probe = Probe(ros_context)
        executor.add_node(probe)
        assert wait_for(lambda: len(probe.cmd_times) > 25, 30.0, executor), 'no control'
        # A window without the storm first, of the same run, for the printed comparison
        # (bench/latency.py takes its medians): 2 s of commands.
        q0 = len(probe.cmd_stamps)
        assert wait_for(lambda: len(probe.cmd_stamps) > q0 + 1
                        and probe.cmd_stamps[-1] - probe.cmd_stamps[q0] >= 2.0, 30.0, executor)
        quiet = probe.cmd_stamps[q0:]
        quiet_gap = max(b - a for a, b in zip(quiet, quiet[1:]))
        storm = subprocess.Popen([sys.executable, os.path.join(REPO, 'test', 'param_storm.py'),
                                  'depth_controller', str(STORM)],
                                 env=env, stdout=subprocess.PIPE, text=True)
        lines = []
        reader = threading.Thread(target=lambda: lines.extend(
            (time.monotonic(), line) for line in storm.stdout), daemon=True)
        reader.start()
        assert wait_for(lambda: lines, 30.0, executor), 'storm did not start'
        n0 = len(probe.cmd_stamps)
        t0 = time.monotonic()
        while storm.poll() is None and time.monotonic() - t0 < 180.0:   # catches a hang only
            executor.spin_once(timeout_sec=0.01)
        reader.join(5.0)
        assert lines[-1][1].startswith('done'), 'storm did not finish'
        _, took, _ = lines[-1][1].split()
        # the commands the controller stamped during the storm, once they have all arrived
        n1 = len(probe.cmd_stamps)
        assert wait_for(lambda: len(probe.cmd_stamps) > n1 + 5, 30.0, executor), 'loop stopped'
        stamps = probe.cmd_stamps[n0:]
        gap = max(b - a for a, b in zip(stamps, stamps[1:]))
        print(f'storm of {STORM} in {float(took):.2f} s: {len(stamps)} commands, largest gap '
              f'between their stamps {gap * 1e3:.1f} ms; quiet window: largest gap '
              f'{quiet_gap * 1e3:.1f} ms')
        assert ctrl.poll() is None, log_text(tmp_path)
        assert gap < STORM_STALL, gap
    finally:
        ctrl.terminate()
        ctrl.wait(timeout=10)
        log.close()
    assert 'Traceback' not in log_text(tmp_path), log_text(tmp_path)


def log_text(tmp_path):
    return (tmp_path / 'controller.log').read_text()


def test_a_parameter_change_runs_the_overdue_control_step_first(ros_context, executor):
    """The parameter storm's fix, checked by the order of events instead of a clock bound: while
    the executor does not get to the control timer (here: not spun; in a storm: busy with the
    requests ahead of it), a set_parameters call finds the step overdue and runs it first, once
    (before the fix: no step until the timer's turn)."""
    probe = Probe(ros_context)
    ctrl = DepthControllerNode(context=ros_context, cli_args=params_args(
        AUTOPILOT_YAML, overrides=['trigger:=timer']))
    for n in (probe, ctrl):
        executor.add_node(n)
    assert wait_for(lambda: ctrl.steps > 10, 10.0, executor), 'no control'
    loop = ctrl.periodic[0]
    # Not spinning from here: the timer cannot run. Wait until the step is overdue (poll's
    # threshold, a quarter period late).
    assert wait_for(lambda: loop.clock() >= loop.next + 0.25 * loop.period, 5.0)
    runs0, steps0 = loop.runs, ctrl.steps
    res = ctrl.set_parameters([Parameter('mode', value='no such mode')])[0]
    assert not res.successful          # refused, and the overdue step ran before it
    assert (loop.runs, ctrl.steps) == (runs0 + 1, steps0 + 1)
    res = ctrl.set_parameters([Parameter('mode', value='no such mode')])[0]
    assert not res.successful          # nothing overdue now: no second step
    assert (loop.runs, ctrl.steps) == (runs0 + 1, steps0 + 1)


class _CountingList(list):
    """A list that counts how often its entries are read (iteration or indexing)."""

    reads = 0

    def __iter__(self):
        _CountingList.reads += 1
        return super().__iter__()

    def __getitem__(self, i):
        _CountingList.reads += 1
        return super().__getitem__(i)


def test_a_huge_array_is_refused_at_once(ros_context, executor):
    """A 1e6-element array: refused by the schema's length bound (64) before any entry is
    looked at (before the fix: every entry converted and checked, 0.25 s). Counted instead of
    timed: the node's whole set_parameters path reads no entry of it, while a 10-entry array
    is read (so the count sees the node's reads). The time is printed; bench/latency.py
    measures it."""
    ctrl = DepthControllerNode(context=ros_context, cli_args=params_args(AUTOPILOT_YAML))
    p = Parameter('fuzzy.e.points', value=_CountingList([0.5] * 1_000_000))
    small = Parameter('fuzzy.e.points', value=_CountingList([0.5] * 10))
    _CountingList.reads = 0
    t0 = time.perf_counter()
    res = ctrl.set_parameters([p])[0]
    took = time.perf_counter() - t0
    print(f'1e6-element array refused in {took * 1e3:.1f} ms: {res.reason}')
    assert not res.successful and 'at most 64' in res.reason, res.reason
    assert _CountingList.reads == 0
    assert not ctrl.set_parameters([small])[0].successful   # 13 points needed
    assert _CountingList.reads > 0
    assert ctrl.get_parameter('fuzzy.e.points').value != [0.5] * 10
    ctrl.destroy_node()


def test_incompatible_qos_is_logged_with_topic_and_policy(ros_context, executor):
    """A best-effort publisher on ``state`` (the controller requests reliable): the log line
    names the topic and the policy (before the fix: '<rclpy._rclpy_pybind11...>')."""
    from rclpy.qos import qos_profile_sensor_data
    ctrl = DepthControllerNode(context=ros_context, cli_args=params_args(AUTOPILOT_YAML))
    lines = []
    ctrl.get_logger().error = lambda msg, **kw: lines.append(msg)
    other = Node('best_effort', context=ros_context)
    other.create_publisher(DepthPlaneState, 'state', qos_profile_sensor_data)
    for n in (ctrl, other):
        executor.add_node(n)
    assert wait_for(lambda: any('incompatible QoS' in m for m in lines), 10.0, executor)
    line = next(m for m in lines if 'incompatible QoS' in m)
    print(line)
    assert "'/state'" in line and 'RELIABILITY' in line and '<rclpy' not in line


def test_one_setpoint_holds_until_replaced(ros_context, executor):
    """One setpoint message (``ros2 topic pub --once``) and a live sensor: control goes on
    with it for 2 s and at least 50 steps, no setpoint failsafe (before the fix: the failsafe
    after 0.5 s). A state failsafe is not this test's (a stalled test process makes its own
    state late)."""
    probe = Probe(ros_context)
    probe.destroy_timer(probe.sp_timer)   # no periodic setpoint
    ctrl = DepthControllerNode(context=ros_context, cli_args=params_args(AUTOPILOT_YAML))
    for n in (probe, ctrl):
        executor.add_node(n)
    assert wait_for(lambda: probe.sp_pub.get_subscription_count() >= 1, 10.0, executor)
    m = DepthSetpoint()
    m.depth = 7.0
    probe.sp_pub.publish(m)
    assert wait_for(lambda: ctrl.autopilot.has_setpoint and ctrl.autopilot.has_state
                    and ctrl.status is not None and not ctrl.status.failsafe, 5.0, executor)
    steps0 = ctrl.steps
    t0 = time.monotonic()
    while time.monotonic() - t0 < 2.0 or ctrl.steps <= steps0 + 50:
        assert time.monotonic() - t0 < 60.0, 'the loop stopped'    # catches a hang only
        executor.spin_once(timeout_sec=0.01)
        assert ctrl.status is None or 'setpoint' not in ctrl.status.failsafe, \
            ctrl.status.failsafe
    assert ctrl.status.depth_setpoint == 7.0
