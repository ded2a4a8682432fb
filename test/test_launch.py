"""The launch files with the real `ros2 launch` (skips with the reason where it is absent).

- simulation.launch.py clock:=sim record:=true: the launch ends by itself when the plant's
  duration is done, the bag holds every step, and `replay_check BAG` (no parameter file given:
  it reads the run's own, stored with the bag, launch overrides included) reproduces every
  command exactly; with the shipped defaults instead it fails and says why.
- autopilot.launch.py with a namespace and remapped vehicle topics: Odometry on the vehicle's
  topic and a setpoint in, the stern-plane command out on the vehicle's actuator topic, the
  controller armed (autostart) and controlling; stopping the launch (SIGINT, as Ctrl-C) leaves
  none of its nodes behind.
- replay_check's reasons (no launch needed): a wall-clock bag is named as such.
"""

import os
import signal
import subprocess

import pytest
from rclpy.node import Node
from ros2_cli import require_ros2, ros_env
from ros_helpers import AUTOPILOT_YAML, wait_for

from auv_depth_control.bag.replay import main as replay_main
from auv_depth_control.bag.replay import ReplayResult
from auv_depth_control.runtime import CONTROL_QOS
from auv_interfaces.msg import ControllerState, DepthSetpoint, SternPlaneCommand


def test_simulation_launch_records_a_replayable_run(tmp_path, domain_id, capsys):
    require_ros2('launch')
    bag = tmp_path / 'run'
    r = subprocess.run(['ros2', 'launch', 'auv_plant_sim', 'simulation.launch.py', 'clock:=sim',
                        'duration:=4', 'mode:=fuzzy_lead', 'record:=true', f'bag:={bag}'],
                       env=ros_env(domain_id), capture_output=True, text=True, timeout=300)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out[-3000:]
    assert 'process has finished cleanly' in out and '[ERROR]' not in out, out[-3000:]
    # One node per name: no helper node renamed by the launch's __node remap.
    assert 'already registered' not in out, out[-3000:]
    stored = sorted(p.name for p in (bag / 'run_params').iterdir())
    # Each package's defaults (the controller's, the simulator's), the lockstep overlay, the
    # launch's own overrides.
    assert stored == ['00_autopilot.yaml', '01_plant_sim.yaml', '02_sim_lockstep.yaml',
                      '03_launch_overrides.yaml']
    assert replay_main([str(bag)]) == 0
    text = capsys.readouterr().out
    assert 'stored with the bag' in text and 'steps 201, compared 201' in text, text
    assert replay_main([str(bag), '--params-file', AUTOPILOT_YAML]) == 1   # pid, not the run's
    assert 'other parameters than the run' in capsys.readouterr().out


class VehicleTopics(Node):
    def __init__(self, context):
        super().__init__('vehicle_topics', context=context)
        from nav_msgs.msg import Odometry
        self.cmds, self.states = [], []
        self.odom = self.create_publisher(Odometry, '/nav/odometry', 10)
        self.sp = self.create_publisher(DepthSetpoint, '/auv1/depth_setpoint', CONTROL_QOS)
        self.create_subscription(SternPlaneCommand, '/actuators/stern_plane',
                                 lambda m: self.cmds.append(m), CONTROL_QOS)
        self.create_subscription(ControllerState, '/auv1/controller_state',
                                 lambda m: self.states.append(m), CONTROL_QOS)
        self.create_timer(0.02, self._tick)
        self._msg = Odometry

    def _tick(self):
        o = self._msg()
        o.header.stamp = self.get_clock().now().to_msg()
        o.header.frame_id = 'odom'
        o.child_frame_id = 'base_link'
        o.pose.pose.position.z = -3.0   # ENU: 3 m below the surface
        o.pose.pose.orientation.w = 1.0
        self.odom.publish(o)
        s = DepthSetpoint()
        s.header.stamp = o.header.stamp
        s.depth = 6.0
        self.sp.publish(s)


def test_autopilot_launch_remaps_the_vehicle_topics(ros_context, executor, domain_id, tmp_path):
    require_ros2('launch')
    veh = VehicleTopics(ros_context)
    executor.add_node(veh)
    log = tmp_path / 'launch.log'
    proc = subprocess.Popen(['ros2', 'launch', 'auv_depth_control', 'autopilot.launch.py',
                             'namespace:=auv1', 'odom:=/nav/odometry',
                             'delta_s_cmd:=/actuators/stern_plane'],
                            env=ros_env(domain_id), stdout=open(log, 'w'),
                            stderr=subprocess.STDOUT, start_new_session=True)
    try:
        assert wait_for(lambda: veh.states and not veh.states[-1].failsafe_active, 90.0,
                        executor), log.read_text()[-3000:]
    finally:
        left = _stop_launch(proc)
    assert not left, f'nodes left running after the launch ended: {left}'
    last = veh.states[-1]
    assert last.depth == pytest.approx(3.0) and last.depth_setpoint == pytest.approx(6.0)
    assert veh.cmds, 'no command on the remapped actuator topic'


def _stop_launch(proc, timeout=60.0):
    """Ctrl-C the launch (its own session: the launch and its nodes), wait for it; then kill
    whatever of that session still runs. Returns the pids that outlived the launch."""
    os.killpg(proc.pid, signal.SIGINT)
    try:
        proc.wait(timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(10.0)
    left = [int(p) for p in os.listdir('/proc') if p.isdigit() and _session(int(p)) == proc.pid]
    for pid in left:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    return left


def _session(pid):
    try:
        with open(f'/proc/{pid}/stat') as f:
            return int(f.read().rsplit(')', 1)[1].split()[4])   # field 6: the session id
    except (OSError, IndexError, ValueError):
        return None


def test_replay_names_a_wall_clock_bag():
    """States and setpoints that never share a stamp: not 'compared 0' with no reason."""
    r = ReplayResult(states=250, setpoints=50, commands=250)
    assert not r.passed(1e-9)
    assert 'wall-clock run' in r.reason(1e-9) and 'wall-clock run' in r.report(1e-9)
