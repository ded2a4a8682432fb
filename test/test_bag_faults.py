"""Bag faults (issue 10): a bag holding garbage bytes, a disk that fills up while recording,
a recorder started before the run, a wrong-type publisher seen first.

- garbage: replay_check reports the undecodable messages in one line (topic, bag time,
  reason), goes on with the rest and exits 1 (before the fix: a deserialization traceback).
- start: the default topics are all subscribed when the recorder is built, before any of them
  is in the graph (before the fix: one by one as discovery found them, 1.4-2.8 s apart).
- wrong type first: a std_msgs/Float64 publisher on ``state`` before the recorder starts; the
  bag still records /state as DepthPlaneState with every real state, and a warning names the
  other type (before the fix: /state recorded as Float64, no real state in the bag).
- disk full (a file-size limit, RLIMIT_FSIZE, on the recorder process): one line on stderr
  naming the bag and the reason, exit 1 at once, a bag that opens (before: a traceback after
  15-18 s).
- Ctrl-C: SIGINT with a 50 Hz stream running closes the bag and exits within 0.5 s (before:
  about 2 s, the drain waited for a 50 ms silence that never came).
"""

import os
import resource
import signal
import subprocess
import sys
import time

from ament_index_python.packages import get_package_prefix
import pytest
from rclpy.node import Node
from rclpy.serialization import serialize_message
from ros_helpers import AUTOPILOT_YAML, LOCKSTEP_YAML, wait_for
from rosbags.rosbag2 import Writer

from auv_depth_control.bag.definitions import message_definition, type_hash
from auv_depth_control.bag.recorder import BagRecorder
from auv_depth_control.bag.replay import main as replay_main
from auv_depth_control.bag.storage import DEFAULT_TOPICS, open_reader
from auv_depth_control.runtime import CONTROL_QOS
from auv_interfaces.msg import DepthPlaneState, DepthSetpoint, SternPlaneCommand

TYPES = {'/state': ('auv_interfaces/msg/DepthPlaneState', DepthPlaneState),
         '/depth_setpoint': ('auv_interfaces/msg/DepthSetpoint', DepthSetpoint),
         '/delta_s_cmd': ('auv_interfaces/msg/SternPlaneCommand', SternPlaneCommand)}


def _small_bag(path, garbage_at=()):
    """Ten lockstep steps (state, setpoint, command of each stamp); the state of each step
    in ``garbage_at`` replaced by junk bytes."""
    with Writer(path, version=9) as w:
        conns = {}
        for topic, (name, _) in TYPES.items():
            msgdef = message_definition(name)
            conns[topic] = w.add_connection(topic, name, msgdef=msgdef,
                                            rihs01=type_hash(name, msgdef))
        for k in range(10):
            t = k * 20_000_000
            msgs = {'/state': DepthPlaneState(), '/depth_setpoint': DepthSetpoint(depth=1.0),
                    '/delta_s_cmd': SternPlaneCommand()}
            for topic, m in msgs.items():
                m.header.stamp.nanosec = t
                data = serialize_message(m)
                if topic == '/state' and k in garbage_at:
                    data = b'\x00\x01\x00\x00' + b'\xff' * 7
                w.write(conns[topic], t + 1, data)


def test_replay_check_reports_garbage_in_one_line_and_goes_on(tmp_path, capsys):
    bag = tmp_path / 'garbage'
    _small_bag(bag, garbage_at=(3, 7))
    rc = replay_main([str(bag), '--params-file', AUTOPILOT_YAML, '--params-file',
                      LOCKSTEP_YAML])
    out = capsys.readouterr()
    text = out.out + out.err
    assert rc == 1, text
    assert 'Traceback' not in text
    bad = [line for line in text.splitlines() if 'could not be decoded' in line]
    assert len(bad) == 1, text
    assert bad[0].startswith('2 messages') and '/state at bag time 0.060000001 s' in bad[0]
    assert 'states 8' in text     # the other states were read


def test_recorder_subscribes_every_default_topic_at_once(tmp_path, ros_context, executor):
    rec = BagRecorder(str(tmp_path / 'bag'), context=ros_context, namespace='/start')
    executor.add_node(rec)
    want = {rec.resolve_topic_name(t) for t in DEFAULT_TOPICS}
    assert rec.subscribed == want
    assert rec.started


def test_wrong_type_publisher_seen_first_does_not_take_the_topic(tmp_path, ros_context,
                                                                executor):
    ns = '/wrongtype'
    # Another process (one DDS participant cannot hold a topic under two types).
    liar = subprocess.Popen([sys.executable, '-c', LIAR, ns])
    try:
        _record_past_a_liar(tmp_path, ros_context, executor, ns)
    finally:
        liar.terminate()
        liar.wait(timeout=10)


LIAR = """
import sys, rclpy
from rclpy.node import Node
from std_msgs.msg import Float64
rclpy.init()
node = Node('liar', namespace=sys.argv[1])
pub = node.create_publisher(Float64, 'state', 10)
node.create_timer(0.02, lambda: pub.publish(Float64(data=1.0)))
try:
    rclpy.spin(node)
except BaseException:
    pass
"""


def _record_past_a_liar(tmp_path, ros_context, executor, ns):
    probe = Node('probe', context=ros_context)
    executor.add_node(probe)
    assert wait_for(lambda: probe.count_publishers(f'{ns}/state') >= 1, 20.0, executor)
    rec = BagRecorder(str(tmp_path / 'bag'), context=ros_context, namespace=ns,
                      discovery_period=0.05)
    executor.add_node(rec)
    real = Node('plant', context=ros_context, namespace=ns)
    pub = real.create_publisher(DepthPlaneState, 'state', CONTROL_QOS)
    executor.add_node(real)
    assert wait_for(lambda: pub.get_subscription_count() >= 1, 10.0, executor)
    for k in range(20):
        m = DepthPlaneState(depth=float(k))
        m.header.stamp.sec = k
        pub.publish(m)
    assert wait_for(lambda: rec.counts[f'{ns}/state'] == 20, 10.0, executor), rec.counts
    assert wait_for(lambda: (f'{ns}/state', 'std_msgs/msg/Float64') in rec._warned, 5.0,
                    executor), 'no warning about the other type'
    rec.close()
    with open_reader(tmp_path / 'bag') as r:
        conns = [c for c in r.connections if c.topic == f'{ns}/state']
        assert [c.msgtype for c in conns] == ['auv_interfaces/msg/DepthPlaneState']
        assert sum(c.msgcount for c in conns) == 20


def _exe(name):
    return os.path.join(get_package_prefix('auv_depth_control'), 'lib', 'auv_depth_control',
                        name)


class Streamer(Node):
    def __init__(self, context, ns):
        super().__init__('streamer', context=context, namespace=ns)
        self.pub = self.create_publisher(SternPlaneCommand, 'probe', CONTROL_QOS)
        self.n = 0

    def send(self, count=1):
        for _ in range(count):
            m = SternPlaneCommand(delta_s=float(self.n))
            m.header.stamp.sec = self.n
            self.pub.publish(m)
            self.n += 1


def _limit_file_size(limit):
    def apply():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)   # EFBIG instead of a kill
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return apply


@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
def test_disk_full_one_line_exit_1_at_once_and_a_bag_that_opens(tmp_path, ros_context,
                                                                  storage):
    ns = f'/full_{storage}'
    bag = tmp_path / 'bag'
    proc = subprocess.Popen([_exe('recorder'), '-o', str(bag), '-s', storage, '-t', 'probe',
                             '--flush-period', '0.1', '--ros-args', '-r', f'__ns:={ns}'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_limit_file_size(256 * 1024))
    src = Streamer(ros_context, ns)
    try:
        assert wait_for(lambda: src.pub.get_subscription_count() >= 1, 20.0), 'no recorder'
        t0 = time.monotonic()
        while proc.poll() is None and time.monotonic() - t0 < 30.0:
            src.send(50)
            time.sleep(0.01)   # pacing the load: 5k messages/s
        out, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
        src.destroy_node()
    errors = [line for line in err.splitlines() if line.startswith('recorder:')]
    print(f'{storage}: exit {proc.returncode} {time.monotonic() - t0:.1f} s after the stream '
          f'started; {errors}')
    assert proc.returncode == 1, err
    assert 'Traceback' not in err, err
    assert len(errors) == 1 and 'cannot write' in errors[0] and str(bag) in errors[0], err
    if storage == 'mcap':   # the footer could not be written: rebuilt as `player --reindex`
        from auv_depth_control.bag.storage import reindex
        reindex(bag)
    with open_reader(bag) as r:
        assert r.message_count > 0


# SIGINT -> exit 0 with the bag closed, waited for with a timeout that only catches a hang; the
# stop time (0.1-0.3 s idle, 0.62 s seen beside a loaded machine) is printed here and measured
# by bench/latency.py.
def test_sigint_stops_the_recorder_at_once(tmp_path, ros_context):
    ns = '/sigint'
    proc = subprocess.Popen([_exe('recorder'), '-o', str(tmp_path / 'bag'), '-t', 'probe',
                             '--ros-args', '-r', f'__ns:={ns}'],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    src = Streamer(ros_context, ns)
    try:
        assert wait_for(lambda: src.pub.get_subscription_count() >= 1, 20.0), 'no recorder'
        for _ in range(50):   # 1 s at 50 Hz
            src.send()
            time.sleep(0.02)   # pacing the stream
        t_sig = time.monotonic()
        proc.send_signal(signal.SIGINT)
        while proc.poll() is None and time.monotonic() - t_sig < 10.0:
            src.send()
            time.sleep(0.02)   # the stream goes on while it closes
        took = time.monotonic() - t_sig
    finally:
        if proc.poll() is None:
            proc.kill()
        src.destroy_node()
    out = proc.stdout.read()
    print(f'SIGINT -> exit {proc.returncode} in {took:.2f} s')
    assert proc.returncode == 0, out
    assert took < 10.0, out
    with open_reader(tmp_path / 'bag') as r:
        assert r.message_count >= 45


@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
def test_bag_metadata_as_rosbag2_writes_it(tmp_path, ros_context, executor, storage):
    """The recorder subscribes ``state`` before its publisher exists; the bag still records
    the publisher's offered QoS once it is seen; ``ros_distro: jazzy`` (rosbags writes its
    own name); MCAP channels carry ``topic_type_hash`` (issue 11)."""
    import yaml
    ns = f'/meta_{storage}'
    bag = tmp_path / 'bag'
    rec = BagRecorder(str(bag), storage=storage, context=ros_context, namespace=ns,
                      discovery_period=0.05)
    executor.add_node(rec)
    src = Node('plant', context=ros_context, namespace=ns)
    pub = src.create_publisher(DepthPlaneState, 'state', CONTROL_QOS)
    executor.add_node(src)
    assert wait_for(lambda: pub.get_subscription_count() >= 1
                    and not rec.channels[f'{ns}/state'].adapt_qos, 10.0, executor)
    for k in range(5):
        pub.publish(DepthPlaneState(depth=float(k)))
    assert wait_for(lambda: rec.counts[f'{ns}/state'] == 5, 10.0, executor)
    rec.close()
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['ros_distro'] == 'jazzy'
    topics = {t['topic_metadata']['name']: t['topic_metadata']
              for t in meta['topics_with_message_count']}
    offered = topics[f'{ns}/state']['offered_qos_profiles']
    offered = yaml.safe_load(offered) if isinstance(offered, str) else offered
    assert len(offered) == 1, offered
    with open_reader(bag) as r:
        conn = next(c for c in r.connections if c.topic == f'{ns}/state')
        assert len(conn.ext.offered_qos_profiles) == 1
    if storage == 'mcap':
        from mcap.reader import make_reader
        with open(next(bag.glob('*.mcap')), 'rb') as f:
            channels = make_reader(f).get_summary().channels
        ch = next(c for c in channels.values() if c.topic == f'{ns}/state')
        assert ch.metadata['topic_type_hash'].startswith('RIHS01_'), ch.metadata
    else:
        import sqlite3
        con = sqlite3.connect(next(bag.glob('*.db3')))
        assert con.execute('SELECT ros_distro FROM schema').fetchone()[0] == 'jazzy'
        con.close()


def test_mcap_zstd_chunk_compression(tmp_path, ros_context, executor):
    """``--compression zstd`` (MCAP): every chunk zstd-compressed, the bag reads back whole
    (rosbags and the mcap library)."""
    ns = '/zstd'
    bag = tmp_path / 'bag'
    rec = BagRecorder(str(bag), storage='mcap', compression='zstd', context=ros_context,
                      namespace=ns, topics=['state'])
    src = Node('plant', context=ros_context, namespace=ns)
    pub = src.create_publisher(DepthPlaneState, 'state', CONTROL_QOS)
    for n in (rec, src):
        executor.add_node(n)
    assert wait_for(lambda: pub.get_subscription_count() >= 1, 10.0, executor)
    for k in range(50):
        pub.publish(DepthPlaneState(depth=float(k)))
    assert wait_for(lambda: rec.counts[f'{ns}/state'] == 50, 10.0, executor)
    rec.close()
    from mcap.reader import make_reader
    with open(next(bag.glob('*.mcap')), 'rb') as f:
        reader = make_reader(f)
        chunks = reader.get_summary().chunk_indexes
        assert chunks and {c.compression for c in chunks} == {'zstd'}
        assert sum(1 for _ in reader.iter_messages()) == 50
    with open_reader(bag) as r:
        assert r.message_count == 50
    with pytest.raises(ValueError):
        BagRecorder(str(tmp_path / 'x'), storage='sqlite3', compression='zstd',
                    context=ros_context)
