"""The lockstep never loses a step without saying so (issue 18), in one process, real DDS.

Family "a stalled recorder": a BagRecorder whose executor the test stops spinning (a real
stall: nothing of it runs) holds the plant back; a WARN every second names it; past
``sim.recorder_stall_limit`` the plant stops the run with an ERROR and the bag's metadata says
``incomplete``. A stall shorter than the limit loses nothing and the bag says ``complete``
with every instant of every lockstep topic.
Family "rogue progress": ``recorder_progress`` from names the plant does not wait for, with a
stamp of -1 s at 10 Hz, neither slows nor stalls the run; a report under the probe's name
from another node does not start the plant before the probe exists.
"""

import threading
import time

import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from ros_helpers import AUTOPILOT_YAML, LOCKSTEP_YAML, params_args, wait_for
from rosbags.highlevel import AnyReader
from std_msgs.msg import Header
from test_lockstep import Probe

from auv_depth_control.bag.recorder import BagRecorder
from auv_depth_control.bag.storage import read_lockstep_status
from auv_depth_control.controller_node import DepthControllerNode
from auv_depth_control.runtime import CONTROL_QOS, make_executor
from auv_depth_control.setpoint_node import SetpointNode
from auv_plant_sim.plant_sim_node import PlantSimNode

DURATION = 6.0
STEPS = int(DURATION * 50) + 1


def _nodes(ctx, participants, limit, subscribers):
    args = params_args(AUTOPILOT_YAML, LOCKSTEP_YAML, overrides=[
        f'plant_sim:sim.duration:={DURATION}',
        f'plant_sim:sim.wait_for_subscribers:={subscribers}',
        f'plant_sim:sim.recorders:={participants}',
        f'plant_sim:sim.recorder_stall_limit:={limit}'])
    return [SetpointNode(context=ctx, cli_args=args),
            DepthControllerNode(context=ctx, cli_args=args),
            PlantSimNode(context=ctx, cli_args=args)]


def _spin_until(cond, timeout, executors, paused=lambda: False, progress=None):
    """Spin the executors until ``cond()``; the last one is skipped while ``paused()`` (the
    stalled participant). With two executors the last one spins in a thread of its own, so
    that neither waits out the other's idle timeout at each callback (spun in turn they did:
    5 ms per callback, most of the run's wall time). Fails after ``timeout`` s, or with
    ``progress`` (e.g. the plant's simulated time) after ``timeout`` s without progress: a
    loaded machine makes the run slow, not wrong."""
    *first, last = executors
    stop = threading.Event()

    def spin_last():
        while not stop.is_set():
            if paused():
                stop.wait(0.005)   # the stall: nothing of this participant runs
            else:
                last.spin_once(timeout_sec=0.005)
    thread = threading.Thread(target=spin_last, daemon=True) if first else None
    if thread is not None:
        thread.start()
    mark, since = (progress() if progress else None), time.monotonic()
    try:
        while not cond():
            if progress is not None and progress() != mark:
                mark, since = progress(), time.monotonic()
            if time.monotonic() - since > timeout:
                return False
            for ex in first or [last]:
                ex.spin_once(timeout_sec=0.005)
        return True
    finally:
        stop.set()
        if thread is not None:
            thread.join()


def _stamps(bag):
    out = {}
    with AnyReader([bag]) as r:
        for c, _, data in r.messages():
            m = r.deserialize(data, c.msgtype)
            st = m.clock if c.topic == '/clock' else getattr(m, 'header', None)
            if st is not None and c.topic != '/clock':
                st = st.stamp
            if st is not None:
                out.setdefault(c.topic, set()).add(st.sec * 10**9 + st.nanosec)
    return out


@pytest.mark.parametrize('stall, limit, complete', [(2.2, 8.0, True), (3.0, 1.2, False)])
def test_a_stalled_recorder_holds_the_plant_then_stops_the_run(ros_context, tmp_path, capfd,
                                                               stall, limit, complete):
    bag = tmp_path / 'bag'
    nodes = _nodes(ros_context, 'recorder', limit, 2)
    rec = BagRecorder(str(bag), storage='mcap', stamp='header', context=ros_context)
    main, rec_ex = make_executor(ros_context), SingleThreadedExecutor(context=ros_context)
    for n in nodes:
        main.add_node(n)
    rec_ex.add_node(rec)
    plant = nodes[2]
    stall_at = []

    def paused():   # the recorder stops for ``stall`` s once the plant is at t = 1 s
        if not stall_at and plant.plant.t >= 1.0:
            stall_at.append(time.monotonic())
        return bool(stall_at) and time.monotonic() - stall_at[0] < stall

    try:
        # 30 s without a simulated step fails (the stall is at most 3 s, the limit 8 s).
        assert _spin_until(lambda: plant.done, 30.0, [main, rec_ex], paused,
                           progress=lambda: plant.plant.t), \
            f'run did not end: t = {plant.plant.t}'
        # The recorder runs again: it takes what waited for it and the plant's end report.
        _spin_until(lambda: rec._end is not None, 5.0, [rec_ex])
        rec.drain(rec_ex)
    finally:
        for n in nodes:
            main.remove_node(n)
            n.destroy_node()
        rec_ex.remove_node(rec)
        rec.destroy_node()   # closes the bag
        main.shutdown()
        rec_ex.shutdown()
    err = capfd.readouterr().err
    warns = err.count('waiting for lockstep participant')
    status, end = read_lockstep_status(bag)
    if complete:
        assert plant.aborted is None and plant.plant.t == pytest.approx(DURATION)
        assert warns >= int(stall) - 1, err[-2000:]   # about one a second while stalled
        assert status == 'complete' and end == (STEPS - 1) * 20_000_000
        got = _stamps(bag)
        want = set(range(0, STEPS * 20_000_000, 20_000_000))
        for topic in ('/clock', '/state', '/depth_setpoint', '/delta_s_cmd'):
            assert got[topic] == want, (topic, len(want - got[topic]))
    else:
        assert plant.aborted and 'recorder' in plant.aborted
        assert 'stopping the run, the recording is incomplete' in err
        assert warns >= 1
        assert status.startswith('incomplete: the plant: incomplete: lockstep participant'), \
            status
        assert plant.plant.t < DURATION


class Rogue(Node):
    """Publishes recorder_progress at 10 Hz under ``claim`` with a stamp of ``stamp_s``."""

    def __init__(self, ctx, name, claim, stamp_s):
        super().__init__(name, context=ctx)
        self.pub = self.create_publisher(Header, 'recorder_progress', CONTROL_QOS)
        self.msg = Header(frame_id=claim)
        self.msg.stamp.sec = stamp_s
        self.create_timer(0.1, lambda: self.pub.publish(self.msg))


def test_rogue_progress_neither_stalls_nor_starts_the_lockstep(ros_context):
    nodes = _nodes(ros_context, Probe.NAME, 30.0, 2)
    plant = nodes[2]
    rogues = [Rogue(ros_context, 'rogue', '/rogue', -1),          # unknown name, -1 s
              Rogue(ros_context, 'impostor', '/probe', 0)]         # the probe's name
    ex = make_executor(ros_context)
    for n in nodes + rogues:
        ex.add_node(n)
    probe = None
    try:
        # No node named /probe publishes progress: the impostor's "matched" does not count.
        assert not wait_for(lambda: plant.started, 3.0, ex)
        probe = Probe(ros_context)
        ex.add_node(probe)
        t0 = time.monotonic()
        assert wait_for(lambda: plant.done, 120.0, ex), f'run did not end: t = {plant.plant.t}'
        wall = time.monotonic() - t0
        wait_for(lambda: len(probe.cmd) >= STEPS, 2.0, ex)
    finally:
        for n in nodes + rogues + ([probe] if probe else []):
            ex.remove_node(n)
            n.destroy_node()
        ex.shutdown()
    assert plant.refused_progress >= 10   # the rogue's, and the impostor's once it runs
    assert set(plant.participants.progress) == {'/probe'}
    assert len(set(probe.state) & set(probe.cmd)) == STEPS
    print(f'{DURATION} s simulated in {wall:.1f} s wall with two rogues')
