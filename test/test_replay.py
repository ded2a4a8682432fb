"""Replay regression on a real recorded lockstep run.

Family "recorded run": plant_sim, depth_controller, setpoint and two recorders (sqlite3 with
reception time; MCAP with the ROS clock following /clock, i.e. sim-time bag stamps) run on one
executor with a private Context (a ROS domain of this module's own) for 20 s of simulation
time (about 2 s wall). Every message the nodes published is in both bags.

Family "replay_check": recomputing every stern-plane command from the recorded state and
setpoint with a fresh Autopilot built from config/autopilot.yaml + config/sim_lockstep.yaml
gives the recorded ones (max |diff| <= 1e-9 rad, exit 0): with the installed executable, from
the MCAP bag in a Python that cannot import auv_interfaces, and in process (exactly 0). With
one gain changed it finds the difference and exits 1; a bag without the run's topics exits 2.
"""

import os
import re
import subprocess
import sys
import time

from ament_index_python.packages import get_package_prefix
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from ros_helpers import AUTOPILOT_YAML, LOCKSTEP_YAML, next_domain_id, params_args, wait_for
from rosbags.rosbag2 import Reader, Writer
from rosbags.typesys import get_typestore, Stores

from auv_depth_control.bag.definitions import typestore_from_connections
from auv_depth_control.bag.recorder import BagRecorder
from auv_depth_control.bag.replay import controller_params, replay_bag
from auv_depth_control.bag.replay import main as replay_main
from auv_depth_control.bag.storage import open_reader
from auv_depth_control.controller_node import DepthControllerNode
from auv_depth_control.setpoint_node import SetpointNode
from auv_interfaces.msg import DepthPlaneState
from auv_plant_sim.plant_sim_node import PlantSimNode

DURATION = 20.0
STEPS = int(DURATION * 50) + 1         # states at 0, 0.02, ..., 20.0 s
TOPICS = ('/state', '/depth_setpoint', '/delta_s_cmd', '/controller_state', '/diagnostics',
          '/clock')
# A domain of this module's own (the shared fixtures hand out 100..199 per test).


def _exe(name):
    return os.path.join(get_package_prefix('auv_depth_control'), 'lib', 'auv_depth_control',
                        name)


def _count_publications(node, counts, stamps):
    """Counts every publication by topic, and the distinct header stamps of ``state`` (a
    loaded machine makes the plant re-send a state whose command is late: the same sample
    again, recorded twice, answered once)."""
    for pub in node.publishers:
        topic = pub.topic_name
        if topic not in TOPICS:
            continue
        counts.setdefault(topic, 0)

        def publish(msg, _orig=pub.publish, _topic=topic):
            counts[_topic] += 1
            if _topic == '/state':
                # The plant publishes its state as CDR bytes (cdr_encode) unless
                # AUV_FAST_CDR=0: read the stamp the way a subscriber would.
                state = (deserialize_message(bytes(msg), DepthPlaneState)
                         if isinstance(msg, (bytes, bytearray, memoryview)) else msg)
                stamps.add((state.header.stamp.sec, state.header.stamp.nanosec))
            _orig(msg)
        pub.publish = publish


@pytest.fixture(scope='module')
def run(tmp_path_factory):
    """One recorded 20 s lockstep run: bags, published and recorded counts, controller steps."""
    out = tmp_path_factory.mktemp('lockstep')
    ctx = Context()
    # A domain of this test process's block (ros_helpers): never another worker's or run's.
    rclpy.init(context=ctx, domain_id=next_domain_id())
    ex = SingleThreadedExecutor(context=ctx)
    nodes = []
    try:
        wall = BagRecorder(str(out / 'wall_sqlite3'), storage='sqlite3', context=ctx,
                           node_name='recorder_wall')
        sim = BagRecorder(str(out / 'sim_mcap'), storage='mcap', context=ctx,
                          node_name='recorder_sim',
                          parameter_overrides=[Parameter('use_sim_time', value=True)])
        args = params_args(AUTOPILOT_YAML, LOCKSTEP_YAML,
                           overrides=[f'plant_sim:sim.duration:={DURATION}'])
        sp = SetpointNode(context=ctx, cli_args=args)
        ct = DepthControllerNode(context=ctx, cli_args=args)
        nodes += [wall, sim, sp, ct]
        for n in nodes:
            ex.add_node(n)
        # Every topic is in the graph (the controller subscribes state and /clock) before the
        # plant exists: the recorders are subscribed before the plant's first state.
        assert wait_for(lambda: wall.subscribed == sim.subscribed == set(TOPICS), 10.0, ex), \
            (wall.subscribed, sim.subscribed)
        published, states = {}, set()
        for n in (sp, ct):
            _count_publications(n, published, states)
        t0 = time.monotonic()
        pl = PlantSimNode(context=ctx, cli_args=args)
        nodes.append(pl)
        _count_publications(pl, published, states)
        ex.add_node(pl)
        # Done = the plant published its last state, and the controller answered it.
        assert wait_for(lambda: pl.done and published['/delta_s_cmd'] == len(states),
                        60.0, ex), f'plant at t = {pl.plant.t}, published {published}'
        sim_wall = time.monotonic() - t0
        # Let the recorders take what is still queued (diagnostics keep coming: compare live).
        assert wait_for(lambda: wall.counts == sim.counts == published, 10.0, ex), \
            (published, wall.counts, sim.counts)
        result = dict(published=dict(published), states=len(states), wall_counts=wall.counts,
                      sim_counts=sim.counts, steps=ct.steps, wall=sim_wall,
                      bags={'sqlite3': out / 'wall_sqlite3', 'mcap': out / 'sim_mcap'})
        wall.close()
        sim.close()
    finally:
        ex.shutdown()
        for n in nodes:
            n.destroy_node()
        rclpy.shutdown(context=ctx)
    print(f"lockstep run: {DURATION} s sim in {result['wall']:.2f} s wall, "
          f"published {result['published']}")
    return result


def _parse(out):
    m = re.search(r'compared (\d+),.*\n.*= ([0-9.e+-]+) rad', out)
    return (int(m[1]), float(m[2])) if m else (0, None)


def _replay_check(bag, *extra, capsys=None):
    """Run replay_check on ``bag`` with the run's parameter files: the installed executable,
    or (with ``capsys``) its ``main`` in this process, which saves an interpreter start."""
    argv = [str(bag), '--params-file', AUTOPILOT_YAML, '--params-file', LOCKSTEP_YAML, *extra]
    if capsys is None:
        p = subprocess.run([_exe('replay_check'), *argv], capture_output=True, text=True,
                           timeout=60)
        rc, out = p.returncode, p.stdout + p.stderr
    else:
        rc = replay_main(argv)
        captured = capsys.readouterr()
        out = captured.out + captured.err
    return rc, out, _parse(out)


# -- recorded run ----------------------------------------------------------------------------
def test_every_published_message_is_recorded(run):
    """Both recorders hold exactly what the nodes published, topic by topic, at full speed."""
    assert run['states'] == STEPS   # every instant once (a re-sent state is published twice)
    assert run['published']['/delta_s_cmd'] == run['steps'] == STEPS
    for storage, bag in run['bags'].items():
        with Reader(bag) as r:
            assert {c.topic: c.msgcount for c in r.connections} == run['published'], storage


def test_sim_time_recorder_stamps_with_simulation_time(run):
    """use_sim_time: bag time is /clock time (0..20 s), not wall time, and at most one
    period behind the state's own stamp (the /clock of the same instant may come after)."""
    with open_reader(run['bags']['mcap']) as r:
        conn = next(c for c in r.connections if c.topic == '/state')
        store = typestore_from_connections([conn])
        for _, t, data in r.messages([conn]):
            stamp = store.deserialize_cdr(data, conn.msgtype).header.stamp
            s = stamp.sec * 1_000_000_000 + stamp.nanosec
            assert 0 <= s - t <= 20_000_000 and t <= DURATION * 1e9


# -- replay_check ----------------------------------------------------------------------------
def test_replay_check_executable_reproduces_every_command(run):
    """The installed replay_check recomputes all 1001 commands within 1e-9 rad: exit 0."""
    rc, out, (compared, max_diff) = _replay_check(run['bags']['sqlite3'])
    assert rc == 0, out
    assert compared == STEPS and max_diff <= 1e-9, out
    assert 'steps without a recorded command 0' in out, out


def test_replay_check_reproduces_every_command_from_mcap_without_auv_interfaces(run):
    """The same from the MCAP bag (its sim-time bag stamps do not matter: header stamps rule),
    in a Python where ``import auv_interfaces`` fails: the types come from the bag."""
    code = ('import sys; sys.modules["auv_interfaces"] = None\n'
            'from auv_depth_control.bag.replay import main\n'
            f'sys.exit(main([{str(run["bags"]["mcap"])!r}, "--params-file", '
            f'{AUTOPILOT_YAML!r}, "--params-file", {LOCKSTEP_YAML!r}]))')
    p = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                       timeout=60)
    compared, max_diff = _parse(p.stdout)
    assert p.returncode == 0 and compared == STEPS and max_diff <= 1e-9, p.stdout + p.stderr


@pytest.mark.parametrize('executable', (True, False))
def test_replay_check_fails_when_a_gain_changes(run, tmp_path, capsys, executable):
    """The same bag (default mode pid) with the depth-loop gain 0.15 -> 0.165 in an overlay
    file: exit 1 (from the executable), and with the pitch-loop kp changed on the command line
    (in process)."""
    overlay = tmp_path / 'changed_gain.yaml'
    overlay.write_text('depth_controller:\n  ros__parameters:\n    outer_pid.kp: 0.165\n')
    extra = ['--params-file', str(overlay)] if executable else ['-p', 'inner_pid.kp:=9.0']
    rc, out, (compared, max_diff) = _replay_check(run['bags']['sqlite3'], *extra,
                                                  capsys=None if executable else capsys)
    assert rc == 1, out
    assert compared == STEPS and max_diff > 1e-3, out
    assert 'FAIL' in out


def test_replay_bag_in_process_matches_exactly(run):
    """The library call gives the same verdict with its details: every step compared, no
    recorded command left over, differences exactly zero (same code, same float64 inputs)."""
    params = controller_params([AUTOPILOT_YAML, LOCKSTEP_YAML])
    res = replay_bag(run['bags']['sqlite3'], params)
    assert res.steps == res.compared == res.commands == STEPS
    assert res.missing == res.unmatched_commands == res.rejected_states == 0
    assert res.max_abs_diff == 0.0 and res.passed(1e-9)


def test_replay_check_rejects_a_bag_without_the_run(tmp_path, capsys):
    """A bag that holds no DepthPlaneState / DepthSetpoint / SternPlaneCommand: exit 2."""
    store = get_typestore(Stores.ROS2_JAZZY)
    bag = tmp_path / 'other'
    with Writer(bag, version=9) as w:
        c = w.add_connection('/clock', 'rosgraph_msgs/msg/Clock', typestore=store)
        msg = store.types['rosgraph_msgs/msg/Clock'](
            clock=store.types['builtin_interfaces/msg/Time'](sec=1, nanosec=0))
        w.write(c, 1, store.serialize_cdr(msg, 'rosgraph_msgs/msg/Clock'))
    rc, out, _ = _replay_check(bag, capsys=capsys)
    assert rc == 2 and 'expected one auv_interfaces/msg/DepthPlaneState topic' in out, out
