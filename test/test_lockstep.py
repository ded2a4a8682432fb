"""The three nodes close the loop in simulation-time lockstep and agree with the core simulator.

Family "in one process": plant_sim, depth_controller and setpoint on one executor with a
private Context. Family "separate processes": each node started from the path `ros2 run` uses
(<prefix>/lib/<package>/<executable>, found through the ament index) on the test's own
ROS_DOMAIN_ID, the loop closing over DDS.

Tolerance: the lockstep makes a node run step for step the computation of
``scenarios.run_scenario`` (same plant, setpoint and controller objects, same order, float64
messages), so the series agree to rounding: 1e-9 m and 1e-9 rad, and the metrics to 1e-6.
"""

import os
import subprocess
import sys
import time

from ament_index_python.packages import get_package_prefix
import numpy as np
import pytest
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_helpers import (
    AUTOPILOT_YAML,
    LOCKSTEP_YAML,
    params_args,
    stop_processes,
    wait_for,
    wait_while_progressing,
)
from std_msgs.msg import Header

from auv_depth_control.controller_node import DepthControllerNode
from auv_depth_control.parameters.controller import (
    controller_from_params,
    CONTROLLER_PARAMS,
)
from auv_depth_control.parameters.schema import load_yaml_params
from auv_depth_control.parameters.setpoint import setpoint_from_params, SETPOINT_PARAMS
from auv_depth_control.runtime import CONTROL_QOS, make_executor, stamp_to_ns, stamp_to_sec
from auv_depth_control.setpoint_node import SetpointNode
from auv_interfaces.msg import DepthPlaneState, SternPlaneCommand
from auv_plant_sim.params import plant_from_params, PLANT_PARAMS
from auv_plant_sim.plant_sim_node import PlantSimNode
from auv_plant_sim.studies.scenarios import run_scenario, Scenario, scenario_metrics

# 30 s: the +10 m step is inside 5 cm from 21.5 s on (the core run of each mode tested here,
# ideal and default actuator), so the final check holds with 8 s to spare; the step-for-step
# equality with the core covers the transient, which ends by then (40 s before: no check
# needed the last 10 s).
DURATION = 30.0


class Probe(Node):
    """Records the state and command streams by stamp, as a lockstep participant: it reports
    on ``recorder_progress`` the last instant it holds both of (-1 s until both subscriptions
    are matched), so a plant run with ``sim.recorders:=probe`` waits for it and it misses no
    step, whatever the machine's load."""

    NAME = 'probe'

    def __init__(self, context):
        super().__init__(self.NAME, context=context)
        self.state, self.cmd = {}, {}
        self._held = [-1, -1]   # last state, last command stamp (ns)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.subs = [self.create_subscription(DepthPlaneState, 'state', self._on_state, qos),
                     self.create_subscription(SternPlaneCommand, 'delta_s_cmd', self._on_cmd,
                                              qos)]
        self.progress_pub = self.create_publisher(Header, 'recorder_progress', CONTROL_QOS)
        self._msg = Header(frame_id=self.get_fully_qualified_name())
        self.create_timer(0.1, self._report, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _report(self):
        held = max(min(self._held), 0)   # 0 before the first message: matched, ready
        if any(s.get_publisher_count() == 0 for s in self.subs):
            held = -1_000_000_000   # not matched yet
        self._msg.stamp.sec, self._msg.stamp.nanosec = divmod(held, 1_000_000_000)
        self.progress_pub.publish(self._msg)

    def _on_state(self, m):
        self.state[round(stamp_to_sec(m.header.stamp), 6)] = (m.depth, m.pitch)
        self._advance(0, stamp_to_ns(m.header.stamp))

    def _on_cmd(self, m):
        self.cmd.setdefault(round(stamp_to_sec(m.header.stamp), 6), m.delta_s)
        self._advance(1, stamp_to_ns(m.header.stamp))

    def _advance(self, i, stamp):
        before = min(self._held)
        self._held[i] = max(self._held[i], stamp)
        if min(self._held) > before:
            self._report()

    def series(self):
        t = np.array(sorted(set(self.state) & set(self.cmd)))
        return t, np.array([self.state[k][0] for k in t]), np.array([self.cmd[k] for k in t])


# The +10 m claim is the paper's, with its ideal actuator (the plant's defaults are a real
# stern plane's since issue 10: 0.4 rad, 0.5 rad/s, 0.1 s lag).
IDEAL_ACTUATOR = ('plant_sim:actuator.limit:=0.0', 'plant_sim:actuator.rate_limit:=0.0',
                  'plant_sim:actuator.time_constant:=0.0')
# Readers of state the plant waits for (sim.wait_for_subscribers), counted on its own
# publisher: the controller (its source probe counts on the controller's own subscription since
# the hperf merge; before, it was a third reader) and the test's probe. Too few let a loaded
# plant start before its publisher had matched the probe, which then lost the first steps.
STATE_READERS = 2


def _load(files, node, specs, overrides):
    values = load_yaml_params(files, node, specs)
    for o in overrides:   # 'node:name:=value', as given to --ros-args -p
        n, _, rest = o.partition(':')
        name, _, value = rest.partition(':=')
        if n == node:
            values[name] = type(values[name])(value) if not isinstance(values[name], str) \
                else value
    return values


def core_run(files, duration, overrides=()):
    """The same run in the in-process simulator, configured from the same YAML files."""
    model, actuator, disturbance, noise, x0 = plant_from_params(
        _load(files, 'plant_sim', PLANT_PARAMS, overrides))
    cp = _load(files, 'depth_controller', CONTROLLER_PARAMS, overrides)
    cfg, _ = controller_from_params(cp)
    sp = setpoint_from_params(_load(files, 'setpoint', SETPOINT_PARAMS, overrides))
    sc = Scenario('yaml', sp, duration=duration, initial_depth=x0[1], disturbance=disturbance)
    s = run_scenario(sc, cfg, model, control_rate=cp['rate_hz'], actuator=actuator,
                     noise=noise)
    return sc, s


def check_against_core(t, depth, delta, files, duration, mode, overrides=()):
    sc, s = core_run(files, duration, overrides)
    n = len(t)
    assert n >= int(duration * 50) - 1, f'only {n} lockstep samples'
    np.testing.assert_allclose(t, s['t'][:n], atol=1e-9)
    np.testing.assert_allclose(depth, s['depth'][:n], atol=1e-9)
    np.testing.assert_allclose(delta, s['delta_s'][:n], atol=1e-9)
    ours = scenario_metrics(sc, {k: v[:n] for k, v in s.items()} | {
        'depth': depth, 'depth_true': depth, 'delta_s': delta})
    ref = scenario_metrics(sc, {k: v[:n] for k, v in s.items()})
    for k in ref:
        np.testing.assert_allclose(ours[k], ref[k], rtol=1e-6, atol=1e-6, err_msg=k)
    # The loop holds the +10 m step (the paper's first claim, for this mode).
    assert abs(depth[-1] - 10.0) < 0.05, (mode, depth[-1])
    assert np.max(np.abs(delta)) <= 0.4 + 1e-12


@pytest.mark.parametrize('mode', ['fuzzy_lead', 'pid'])
def test_three_nodes_in_one_process_match_core(ros_context, mode):
    """In one process, the lockstep run equals the core simulator's run step for step."""
    over = [*IDEAL_ACTUATOR, f'plant_sim:sim.duration:={DURATION}',
            f'depth_controller:mode:={mode}',
            f'plant_sim:sim.wait_for_subscribers:={STATE_READERS}',
            f'plant_sim:sim.recorders:={Probe.NAME}']
    args = params_args(AUTOPILOT_YAML, LOCKSTEP_YAML, overrides=over)
    executor = make_executor(ros_context)   # as the nodes' own main spins them
    probe = Probe(ros_context)
    nodes = [SetpointNode(context=ros_context, cli_args=args),
             DepthControllerNode(context=ros_context, cli_args=args),
             PlantSimNode(context=ros_context, cli_args=args)]
    try:
        for n in [probe] + nodes:
            executor.add_node(n)
        # No bound on the run's wall time (slow under load is not wrong): 60 s without a step.
        assert wait_while_progressing(lambda: nodes[2].done, lambda: nodes[2].plant.t, 60.0,
                                      executor), \
            f'lockstep run stalled: t = {nodes[2].plant.t} s'
        wait_for(lambda: len(probe.cmd) >= len(probe.state), 2.0, executor)
    finally:
        for n in [probe] + nodes:
            executor.remove_node(n)
            n.destroy_node()
        executor.shutdown()
    t, depth, delta = probe.series()
    files = [AUTOPILOT_YAML, LOCKSTEP_YAML]
    check_against_core(t, depth, delta, files, DURATION, mode, over)
    assert nodes[1].autopilot.rejected_state == 0


def executable(package, name):
    path = os.path.join(get_package_prefix(package), 'lib', package, name)
    assert os.access(path, os.X_OK), path
    return path


def test_three_processes_close_the_loop_over_dds(ros_context, executor, domain_id, tmp_path):
    """Each node in its own process, started as `ros2 run` would: the same run over DDS."""
    executor = make_executor(ros_context)   # EventsExecutor: the probe must keep up
    over = [*IDEAL_ACTUATOR, f'plant_sim:sim.duration:={DURATION}',
            f'plant_sim:sim.wait_for_subscribers:={STATE_READERS}',
            f'plant_sim:sim.recorders:={Probe.NAME}']
    args = params_args(AUTOPILOT_YAML, LOCKSTEP_YAML, overrides=over)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    probe = Probe(ros_context)
    executor.add_node(probe)
    procs = []
    try:
        for pkg, exe in (('auv_depth_control', 'setpoint'),
                         ('auv_depth_control', 'depth_controller'),
                         ('auv_plant_sim', 'plant_sim')):
            log = open(tmp_path / f'{exe}.log', 'w')
            procs.append(subprocess.Popen([executable(pkg, exe)] + args, env=env,
                                          stdout=log, stderr=subprocess.STDOUT))
        plant = procs[2]
        t0 = time.monotonic()
        finished = wait_while_progressing(lambda: plant.poll() is not None,
                                          lambda: len(probe.state), 120.0, executor)
        wall = time.monotonic() - t0
        assert finished, 'plant did not finish the run'
        assert plant.returncode == 0, (tmp_path / 'plant_sim.log').read_text()
        wait_for(lambda: len(probe.cmd) >= len(probe.state), 2.0, executor)
    finally:
        stop_processes(procs)
    executor.remove_node(probe)
    probe.destroy_node()
    for p in procs[:2]:
        assert p.returncode in (0, -15), p.returncode   # ended cleanly on SIGTERM
    t, depth, delta = probe.series()
    check_against_core(t, depth, delta, [AUTOPILOT_YAML, LOCKSTEP_YAML], DURATION, 'fuzzy_lead',
                       over)
    print(f'{DURATION} s simulated in {wall:.1f} s wall', file=sys.stderr)
