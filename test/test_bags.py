"""The bag recorder and player: round trips, self-describing bags, kill -9, SIGINT/SIGTERM.

Families:
- "round trip": live rclpy publishers (private Context, the test's own ROS_DOMAIN_ID) into
  ``BagRecorder`` in each storage, read back with rosbags: every published message is in the
  bag (counts equal), byte for byte as it arrived, with its type, hash, QoS and timestamp
  (reception time, or the header stamp); a topic whose best-effort publisher appears late is
  recorded too.
- "self-describing": the custom auv_interfaces types decode with a rosbags typestore fed only
  from the definitions stored in the bag, and with mcap-ros2-support's decoder for MCAP.
- "player": ``BagPlayer`` republishes the recorded bytes with the recorded timing (rate
  factor, topic selection, remapping, loop, /clock); the ``player`` executable does it over DDS.
- "kill -9": a recorder process killed with SIGKILL leaves every message up to its last flush
  readable (sqlite3 directly, both storages after ``player --reindex``), nothing corrupted;
  the loss is printed (run with -s).
- "signals": SIGINT and SIGTERM make the ``recorder`` executable close the bag properly
  (exit 0, metadata.yaml, MCAP summary and footer) with nothing lost.
The recorder processes run side by side within a test (one per storage or signal) to keep
the DDS discovery and acknowledgement waits (about 1 s and 3 s) from adding up.
"""

import os
import re
import signal
import sqlite3
import subprocess
import threading
import time

from ament_index_python.packages import get_package_prefix
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import pytest
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from ros_helpers import wait_for
from rosbags.interfaces import QosReliability
from rosbags.rosbag2 import Reader
from rosgraph_msgs.msg import Clock

from auv_depth_control.bag.definitions import typestore_from_connections
from auv_depth_control.bag.player import BagPlayer
from auv_depth_control.bag.player import main as player_main
from auv_depth_control.bag.recorder import BagRecorder
from auv_depth_control.bag.storage import open_reader, reindex, scan_mcap, storage_file
from auv_depth_control.exceptions import BagError
from auv_depth_control.runtime import CONTROL_QOS
from auv_interfaces.msg import (
    ControllerState,
    DepthPlaneState,
    DepthSetpoint,
    SternPlaneCommand,
)

STORAGES = ('sqlite3', 'mcap')
N = 200                     # messages per topic in a round trip
NS = '/rt'
TOPICS = {                  # resolved name -> (class, QoS)
    f'{NS}/state': (DepthPlaneState, CONTROL_QOS),
    f'{NS}/depth_setpoint': (DepthSetpoint, CONTROL_QOS),
    f'{NS}/delta_s_cmd': (SternPlaneCommand, CONTROL_QOS),
    f'{NS}/controller_state': (ControllerState, CONTROL_QOS),
    '/diagnostics': (DiagnosticArray, 10),
    '/clock': (Clock, 10),
}
# Deep publisher history for the cross-process tests: what is measured is the recorder.
DEEP_QOS = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE)


def _exe(name):
    return os.path.join(get_package_prefix('auv_depth_control'), 'lib', 'auv_depth_control',
                        name)


def _message(cls, i):
    """The i-th test message of a type: every field derived from i."""
    m = cls()
    stamp = m.clock if cls is Clock else m.header.stamp
    stamp.sec, stamp.nanosec = 1000 + i, 1000 * i
    if cls is DepthPlaneState:
        m.header.frame_id = 'base_link'
        m.depth, m.depth_rate, m.pitch, m.pitch_rate = i * 0.5, -i * 1e-3, i * 1e-4, 1.0 / (i + 1)
    elif cls is DepthSetpoint:
        m.depth, m.has_depth_rate, m.depth_rate = 10.0 + i, bool(i % 2), i * 0.01
    elif cls is SternPlaneCommand:
        m.delta_s = (i - N / 2) * 1e-3
    elif cls is ControllerState:
        m.mode, m.depth, m.delta_s = 'fuzzy_lead', float(i), i * 1e-3
        m.failsafe_reason = 'x' * (i % 7)
        m.rejected_state_samples = i
    elif cls is DiagnosticArray:
        m.status = [DiagnosticStatus(level=DiagnosticStatus.WARN, name=f'st{i}',
                                     values=[KeyValue(key='i', value=str(i))])]
    return m


class Publishers(Node):
    """One publisher per test topic; remembers the messages it sent."""

    def __init__(self, context):
        super().__init__('bag_test_publishers', context=context)
        self.pubs = {t: self.create_publisher(cls, t, qos) for t, (cls, qos) in TOPICS.items()}
        self.sent = {t: [] for t in TOPICS}

    def publish_round(self, i):
        for topic, (cls, _) in TOPICS.items():
            msg = _message(cls, i)
            self.pubs[topic].publish(msg)
            self.sent[topic].append(msg)


class Sink(Node):
    """Raw subscriptions {topic: type}: (steady receive time, bytes as they arrived)."""

    def __init__(self, context, topics, name='bag_test_sink'):
        super().__init__(name, context=context)
        self.got = {t: [] for t in topics}
        for t, cls in topics.items():
            self.create_subscription(
                cls, t, lambda d, t=t: self.got[t].append((time.monotonic(), d)), DEEP_QOS,
                raw=True)


def _record(tmp_path, executor, ctx, storage, stamp='receive', n=N):
    """Record n rounds of every test topic; returns (bag, publishers, t_before, t_after)."""
    bag = tmp_path / f'bag_{storage}_{stamp}'
    pubs = Publishers(ctx)
    wire = Sink(ctx, {t: cls for t, (cls, _) in TOPICS.items()}, 'bag_test_wire')
    rec = BagRecorder(str(bag), storage=storage, stamp=stamp, context=ctx, namespace=NS,
                      topics=['state', 'depth_setpoint', 'delta_s_cmd', 'controller_state',
                              '/diagnostics', '/clock'])
    for node in (pubs, wire, rec):
        executor.add_node(node)
    assert wait_for(lambda: rec.subscribed == set(TOPICS)
                    and all(p.get_subscription_count() >= 2 for p in pubs.pubs.values()),
                    10.0, executor), f'recorder subscribed only {rec.subscribed}'
    t_before = time.time_ns()
    for i in range(n):
        pubs.publish_round(i)
        executor.spin_once(timeout_sec=0.0)
    assert wait_for(lambda: all(v == n for v in rec.counts.values())
                    and all(len(v) == n for v in wire.got.values()), 10.0, executor), \
        rec.counts
    t_after = time.time_ns()
    rec.close()
    pubs.wire = {t: [d for _, d in v] for t, v in wire.got.items()}
    return bag, pubs, t_before, t_after


# -- round trip ------------------------------------------------------------------------------
@pytest.mark.parametrize('storage', STORAGES)
def test_round_trip_counts_contents_types_and_receive_stamps(tmp_path, ros_context, executor,
                                                             storage):
    """Every published message is in the bag, byte for byte, with type, hash, QoS and a
    reception timestamp inside the publishing window, in publishing order."""
    bag, pubs, t0, t1 = _record(tmp_path, executor, ros_context, storage)
    assert (bag / 'metadata.yaml').is_file()
    with Reader(bag) as r:     # plain rosbags reader: the bag is complete
        by_topic = {c.topic: c for c in r.connections}
        assert set(by_topic) == set(TOPICS)
        assert r.message_count == N * len(TOPICS)
        for topic, (cls, _) in TOPICS.items():
            c = by_topic[topic]
            assert c.msgtype == cls.__module__.split('.')[0] + '/msg/' + cls.__name__
            assert c.msgcount == N
            assert c.digest == str(pubs.get_publishers_info_by_topic(topic)[0].topic_type_hash)
            assert c.ext.offered_qos_profiles[0].reliability == QosReliability.RELIABLE
            rows = list(r.messages([c]))
            assert [bytes(d) for _, _, d in rows] == pubs.wire[topic]     # as they arrived
            assert [deserialize_message(d, cls) for _, _, d in rows] == pubs.sent[topic]
            stamps = [t for _, t, _ in rows]
            assert stamps == sorted(stamps)
            assert t0 <= stamps[0] and stamps[-1] <= t1


@pytest.mark.parametrize('storage', STORAGES)
def test_header_stamp_option_uses_message_stamps(tmp_path, ros_context, executor, storage):
    """--stamp header: bag time is each message's own header (or /clock) stamp."""
    bag, _, _, _ = _record(tmp_path, executor, ros_context, storage, stamp='header', n=20)
    with open_reader(bag) as r:
        for c in r.connections:
            got = [t for _, t, _ in r.messages([c])]
            assert got == [(1000 + i) * 1_000_000_000 + 1000 * i for i in range(20)], c.topic


def test_topic_seen_before_its_publisher_adapts_to_best_effort(tmp_path, ros_context,
                                                               executor):
    """A topic known only from a subscriber is subscribed at once (reliable); when its
    publisher appears offering best effort only, the recorder subscribes again to match, and
    records everything."""
    bag = tmp_path / 'late'
    listener = Sink(ros_context, {'/late': SternPlaneCommand}, 'bag_test_listener')
    rec = BagRecorder(str(bag), topics=['/late'], context=ros_context, discovery_period=0.05)
    executor.add_node(listener)
    executor.add_node(rec)
    assert wait_for(lambda: rec.subscribed == {'/late'}, 10.0, executor)
    talker = Node('bag_test_talker', context=ros_context)
    pub = talker.create_publisher(SternPlaneCommand, '/late', QoSProfile(
        depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
    executor.add_node(talker)
    ch = rec.channels['/late']
    assert wait_for(lambda: not ch.adapt_qos and pub.get_subscription_count() >= 1
                    and ch.subscription.get_publisher_count() >= 1, 10.0, executor)
    for i in range(20):
        pub.publish(SternPlaneCommand(delta_s=float(i)))
        executor.spin_once(timeout_sec=0.0)
    assert wait_for(lambda: rec.counts['/late'] == 20, 10.0, executor), rec.counts
    rec.close()
    assert _probe_values(bag) == [float(i) for i in range(20)]


# -- self-describing -------------------------------------------------------------------------
@pytest.mark.parametrize('storage', STORAGES)
def test_custom_types_decode_from_stored_definitions_only(tmp_path, ros_context, executor,
                                                          storage):
    """A typestore that starts empty and learns only the bag's stored definitions decodes every
    topic, nested std_msgs/Header and builtin_interfaces/Time included."""
    bag, _, _, _ = _record(tmp_path, executor, ros_context, storage, n=5)
    with open_reader(bag) as r:
        store = typestore_from_connections(r.connections)
        assert 'auv_interfaces/msg/ControllerState' in store.fielddefs
        assert {'std_msgs/msg/Header', 'builtin_interfaces/msg/Time'} <= set(store.fielddefs)
        state = next(c for c in r.connections if c.topic == f'{NS}/state')
        assert 'MSG: std_msgs/Header' in state.msgdef.data
        assert 'MSG: builtin_interfaces/Time' in state.msgdef.data
        msgs = [store.deserialize_cdr(d, c.msgtype) for c, _, d in r.messages([state])]
    assert [m.depth for m in msgs] == [i * 0.5 for i in range(5)]
    assert msgs[3].header.stamp.sec == 1003 and msgs[3].header.frame_id == 'base_link'


def test_mcap_decodes_with_mcap_ros2_support(tmp_path, ros_context, executor):
    """The independent MCAP reader and its ROS 2 decoder read the bag (summary, schemas)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    bag, _, _, _ = _record(tmp_path, executor, ros_context, 'mcap', n=5)
    path, _ = storage_file(bag)
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary.statistics.message_count == 5 * len(TOPICS)
        got = {}
        for schema, channel, _, msg in reader.iter_decoded_messages():
            got.setdefault(channel.topic, []).append((schema.name, msg))
    assert got[f'{NS}/controller_state'][4][0] == 'auv_interfaces/msg/ControllerState'
    assert got[f'{NS}/controller_state'][4][1].failsafe_reason == 'xxxx'
    assert [m.delta_s for _, m in got[f'{NS}/delta_s_cmd']] == \
        [(i - N / 2) * 1e-3 for i in range(5)]
    assert got['/diagnostics'][2][1].status[0].values[0].value == '2'


# -- player ----------------------------------------------------------------------------------
def _play_in_thread(player):
    result = {}
    th = threading.Thread(target=lambda: result.setdefault('n', player.play()), daemon=True)
    th.start()
    return th, result


def test_player_replays_bytes_timing_selection_remap_and_clock(tmp_path, ros_context,
                                                               executor):
    """Selected topics come out remapped, byte-identical, spaced as recorded / rate, and
    /clock carries the bag time of each message."""
    bag, pubs, _, _ = _record(tmp_path, executor, ros_context, 'sqlite3', stamp='header', n=20)
    # header stamps are 1 s apart: at rate 20 the 20 messages span 19 / 20 = 0.95 s
    cmd = f'{NS}/delta_s_cmd'
    sink = Sink(ros_context, {'/replayed/cmd': SternPlaneCommand, '/clock': Clock})
    player = BagPlayer(str(bag), rate=20.0, topics=[cmd], remap={cmd: '/replayed/cmd'},
                       clock_hz=100.0, context=ros_context)
    executor.add_node(sink)
    executor.add_node(player)
    assert player.topics == [cmd]
    assert wait_for(lambda: player.wait_for_subscribers(0.0)
                    and player.clock_pub.get_subscription_count() >= 1, 10.0, executor)
    th, result = _play_in_thread(player)

    def clock_secs():
        return [int.from_bytes(d[4:8], 'little') for _, d in sink.got['/clock']]
    assert wait_for(lambda: len(sink.got['/replayed/cmd']) == 20 and not th.is_alive()
                    and 1019 in clock_secs(), 10.0, executor)
    assert result['n'] == 20
    got = sink.got['/replayed/cmd']
    assert [bytes(d) for _, d in got] == pubs.wire[cmd]
    span = got[-1][0] - got[0][0]
    assert 0.95 - 0.01 <= span <= 0.95 + 0.25, span
    clocks = clock_secs()
    assert clocks == sorted(clocks) and clocks[0] == 1000 and clocks[-1] == 1019
    assert len(clocks) > 40      # 100 Hz between the messages, not only one per message
    assert {1000 + i for i in range(20)} <= set(clocks)


def test_player_loop_repeats_until_stopped(tmp_path, ros_context, executor):
    """loop=True starts over at the end; stop() ends playback."""
    bag, _, _, _ = _record(tmp_path, executor, ros_context, 'mcap', stamp='header', n=5)
    cmd = f'{NS}/delta_s_cmd'
    sink = Sink(ros_context, {'/replayed/cmd': SternPlaneCommand})
    player = BagPlayer(str(bag), rate=1000.0, topics=[cmd], remap={cmd: '/replayed/cmd'},
                       loop=True, context=ros_context)
    executor.add_node(sink)
    executor.add_node(player)
    assert wait_for(lambda: player.wait_for_subscribers(0.0), 10.0, executor)
    th, result = _play_in_thread(player)
    assert wait_for(lambda: len(sink.got['/replayed/cmd']) >= 12, 10.0, executor)
    player.stop()
    th.join(5.0)
    assert not th.is_alive() and result['n'] >= 12
    data = [bytes(d) for _, d in sink.got['/replayed/cmd']]
    assert data[5:10] == data[0:5]


def test_player_executable_over_dds(tmp_path, ros_context, executor, capsys):
    """`player BAG -r 100 --remap ... --wait-for-subscribers` in its own process delivers every
    message to this process; `player --info` lists the bag."""
    bag, pubs, _, _ = _record(tmp_path, executor, ros_context, 'sqlite3', stamp='header', n=10)
    cmd = f'{NS}/delta_s_cmd'
    assert player_main(['player', '--info', str(bag)]) == 0
    info = capsys.readouterr().out
    assert f'{cmd}  [auv_interfaces/msg/SternPlaneCommand]  10 messages' in info, info
    sink = Sink(ros_context, {'/replayed/cmd': SternPlaneCommand})
    executor.add_node(sink)
    proc = subprocess.Popen([_exe('player'), str(bag), '-r', '100', '-t', cmd, '--remap',
                             f'{cmd}:=/replayed/cmd', '--wait-for-subscribers', '10'],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        arrived = wait_for(lambda: len(sink.got['/replayed/cmd']) == 10, 20.0, executor)
        rc = proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
        out = proc.communicate()[0]
    assert arrived and rc == 0, out
    assert [bytes(d) for _, d in sink.got['/replayed/cmd']] == pubs.wire[cmd], out


# -- recorder processes: kill -9 and signals ---------------------------------------------------
def _start_recorder(bag, storage, flush_period, ns='/proc'):
    return subprocess.Popen(
        [_exe('recorder'), '-o', str(bag), '-s', storage, '-t', 'probe',
         '--flush-period', str(flush_period), '--discovery-period', '0.05',
         '--ros-args', '-r', f'__ns:={ns}'],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _flushed(bag):
    """Messages the bag's storage file holds on disk right now (-1 while unreadable)."""
    try:
        path, storage = storage_file(bag)
    except BagError:
        return -1
    if storage == 'mcap':
        return len(scan_mcap(path)[2])
    try:
        con = sqlite3.connect(f'file:{path}?mode=ro', uri=True, timeout=0.05)
        try:
            return con.execute('SELECT count(*) FROM messages').fetchone()[0]
        finally:
            con.close()
    except sqlite3.OperationalError:   # locked during a commit, or tables not there yet
        return -1


class Probe(Node):
    def __init__(self, context, ns='/proc'):
        super().__init__('bag_test_probe', context=context, namespace=ns)
        self.pub = self.create_publisher(SternPlaneCommand, 'probe', DEEP_QOS)
        self.n = 0

    def burst(self, count):
        for _ in range(count):
            m = SternPlaneCommand(delta_s=float(self.n))
            m.header.stamp.sec = self.n
            self.pub.publish(m)
            self.n += 1


def stream(probes, duration, rate):
    """Each probe publishes at ``rate`` Hz for ``duration`` s; returns the steady times."""
    times, start = [], time.monotonic()
    while (now := time.monotonic()) < start + duration:
        for probe in probes:
            probe.burst(1)
        times.append(now)
        # pacing the load (not waiting for a condition)
        time.sleep(max(0.0, start + len(times) / rate - time.monotonic()))
    return times


def _probe_values(bag):
    with open_reader(bag) as r:
        store = typestore_from_connections(r.connections)
        return [store.deserialize_cdr(d, c.msgtype).delta_s for c, _, d in r.messages()]


def test_kill_9_keeps_everything_up_to_the_last_flush(tmp_path, ros_context):
    """One recorder per storage, side by side. Batch A is seen on disk, then a 1 kHz stream
    runs until SIGKILL: after recovery each bag holds a gap-free, intact prefix with all of A,
    and only messages published within the last flush period (plus delivery) are lost. A
    sqlite3 bag reads straight from its .db3; an MCAP bag needs `player --reindex` first."""
    n_a, flush = 300, 0.25
    cases = []
    try:
        for storage in STORAGES:
            bag = tmp_path / f'killed_{storage}'
            probe = Probe(ros_context, ns=f'/kill_{storage}')
            cases.append((storage, bag, probe,
                          _start_recorder(bag, storage, flush, ns=f'/kill_{storage}')))
        for _, bag, probe, _ in cases:
            assert wait_for(lambda: probe.pub.get_subscription_count() >= 1, 15.0), \
                'recorder did not subscribe'
            probe.burst(n_a)
        for _, bag, probe, _ in cases:
            assert wait_for(lambda: _flushed(bag) == n_a, 10.0), _flushed(bag)
        times = stream([probe for _, _, probe, _ in cases], 0.6, 1000.0)
        t_kill = time.monotonic()
        for *_, proc in cases:
            proc.kill()
        for *_, proc in cases:
            proc.wait(timeout=10)
    finally:
        outs = []
        for *_, probe, proc in cases:
            if proc.poll() is None:
                proc.kill()
            outs.append(proc.communicate()[0])
            probe.destroy_node()
    for (storage, bag, _, proc), out in zip(cases, outs):
        assert proc.returncode == -signal.SIGKILL, out
        assert not (bag / 'metadata.yaml').exists()
        if storage == 'sqlite3':
            direct = _probe_values(bag)        # read straight from the .db3
            kept = reindex(bag)
        else:
            with pytest.raises(BagError, match='reindex'):
                _probe_values(bag)
            rc = subprocess.run([_exe('player'), '--reindex', str(bag)], capture_output=True,
                                text=True, timeout=30)
            assert rc.returncode == 0, rc.stdout + rc.stderr
            kept = int(re.search(r'reindexed: (\d+) messages', rc.stdout)[1])
        with Reader(bag) as r:                 # complete again for any rosbag2 reader
            assert r.message_count == kept
        values = _probe_values(bag)
        assert values == [float(i) for i in range(kept)]        # a prefix, intact
        total = n_a + len(times)
        assert n_a <= kept <= total
        if storage == 'sqlite3':
            assert direct == values
        age = t_kill - times[kept - n_a] if kept < total else 0.0   # oldest lost message
        assert age <= flush + 0.5, (storage, kept, total, age)
        print(f'kill -9 ({storage}, flush period {flush} s): published {total}, kept {kept}, '
              f'lost {total - kept} = the last {age * 1e3:.0f} ms before the kill')


SIGNAL_CASES = [('sqlite3', signal.SIGINT), ('mcap', signal.SIGTERM), ('sqlite3', signal.SIGTERM),
                ('mcap', signal.SIGINT)]


def test_sigint_and_sigterm_close_the_bag(tmp_path, ros_context):
    """SIGINT / SIGTERM, each storage (four recorders side by side): exit 0, metadata.yaml
    written, MCAP with summary and footer, and every message the recorder's middleware
    acknowledged before the signal is in the bag, although none was flushed yet (flush period
    60 s): closing writes it all."""
    n = 250
    cases = []
    try:
        for k, (storage, sig) in enumerate(SIGNAL_CASES):
            bag = tmp_path / f'signalled_{k}'
            probe = Probe(ros_context, ns=f'/sig{k}')
            cases.append((storage, sig, bag, probe,
                          _start_recorder(bag, storage, 60.0, ns=f'/sig{k}')))
        for *_, probe, _ in cases:
            assert wait_for(lambda: probe.pub.get_subscription_count() >= 1, 15.0), \
                'recorder did not subscribe'
            probe.burst(n)
        for *_, probe, _ in cases:   # acknowledged = in the recorder's reader (about 3 s)
            assert probe.pub.wait_for_all_acked(Duration(seconds=10))
        for storage, sig, bag, _, proc in cases:
            assert _flushed(bag) <= 0      # nothing on disk yet
            proc.send_signal(sig)
        for *_, proc in cases:
            proc.wait(timeout=10)
    finally:
        outs = []
        for *_, probe, proc in cases:
            if proc.poll() is None:
                proc.kill()
            outs.append(proc.communicate()[0])
            probe.destroy_node()
    for (storage, sig, bag, _, proc), out in zip(cases, outs):
        assert proc.returncode == 0, out
        assert 'Traceback' not in out and f'{signal.Signals(sig).name}: closing' in out, out
        assert (bag / 'metadata.yaml').is_file()
        with Reader(bag) as r:
            assert r.message_count == n
            assert [c.msgcount for c in r.connections] == [n]
        if storage == 'mcap':
            from mcap.reader import make_reader
            with open(storage_file(bag)[0], 'rb') as f:
                summary = make_reader(f).get_summary()
            assert summary is not None and summary.statistics.message_count == n
        assert _probe_values(bag) == [float(i) for i in range(n)]
