"""Damaged MCAP bags (issue 18): lost data is reported by name, never taken for a controller
mismatch, and a truncated file's error names the fix.

The bags are real MCAP files written the way the recorder writes them (rosbags' Writer, one
chunk per ``flush_writer``), holding a replayable lockstep run: the states, setpoints and
the commands a real ``Autopilot`` computed from them (the intact bag passes replay_check,
the control case). Then one file is damaged in a way other than the issue's (a corrupt chunk
of 133 states, a truncated file):
- one message record's length overwritten inside chunk 2 (the records after it misparse);
- the opcode of chunk 4's record overwritten (the index points at something else);
- 40 bytes of chunk 1's zstd stream overwritten (it does not decompress);
- two chunks damaged at once (counts add up per topic);
- the file truncated inside a chunk, inside the summary, and by one byte of the footer.
Before the fix: an OverflowError traceback from rosbags, or every message read "intact" with
replay_check reporting "the replayed commands differ ... other parameters"; a truncated file:
"cannot read: File end magic is invalid." with no word of `player --reindex`.
"""

import math
import re
import subprocess

from ament_index_python.packages import get_package_prefix
import pytest
from rclpy.serialization import serialize_message
from ros_helpers import AUTOPILOT_YAML, LOCKSTEP_YAML
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer

from auv_depth_control.autopilot import Autopilot
from auv_depth_control.bag.definitions import message_definition, type_hash
from auv_depth_control.bag.replay import controller_params
from auv_depth_control.bag.replay import main as replay_main
from auv_depth_control.bag.storage import flush_writer, lost_data, open_reader, reindex
from auv_depth_control.exceptions import BagError
from auv_depth_control.parameters.controller import controller_from_params
from auv_interfaces.msg import DepthPlaneState, DepthSetpoint, SternPlaneCommand

PER_CHUNK, CHUNKS = 60, 6
FILES = [AUTOPILOT_YAML, LOCKSTEP_YAML]
TYPES = {'/state': ('auv_interfaces/msg/DepthPlaneState', DepthPlaneState),
         '/depth_setpoint': ('auv_interfaces/msg/DepthSetpoint', DepthSetpoint),
         '/delta_s_cmd': ('auv_interfaces/msg/SternPlaneCommand', SternPlaneCommand)}


def _stamp(msg, ns):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)


def step_ns(k):
    return (k + 1) * 20_000_000


def write_run(bag, zstd=False):
    """A lockstep run of PER_CHUNK * CHUNKS steps, one chunk per PER_CHUNK steps; returns
    the bag's MCAP file."""
    params = controller_params(FILES)
    cfg, settings = controller_from_params(params)
    ap = Autopilot(cfg, settings, 1.0 / params['rate_hz'])
    w = Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP)
    if zstd:
        w.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    with w:
        conns = {}
        for topic, (name, _) in TYPES.items():
            msgdef = message_definition(name)
            conns[topic] = w.add_connection(topic, name, msgdef=msgdef,
                                            rihs01=type_hash(name, msgdef))
        for k in range(PER_CHUNK * CHUNKS):
            ns = step_ns(k)
            t = ns * 1e-9
            depth = 5.0 + 0.4 * math.sin(0.7 * t)
            state = DepthPlaneState(depth=depth, depth_rate=0.28 * math.cos(0.7 * t),
                                    pitch=0.05 * math.sin(0.3 * t))
            setpoint = DepthSetpoint(depth=7.5)
            assert ap.on_state(t, state.depth, state.depth_rate, state.pitch,
                               state.pitch_rate, t, None, None, clock=t) == ''
            assert ap.on_setpoint(setpoint.depth, None, t) == ''
            cmd = SternPlaneCommand(delta_s=ap.step(t).delta_s)
            for topic, msg in (('/state', state), ('/depth_setpoint', setpoint),
                               ('/delta_s_cmd', cmd)):
                _stamp(msg, ns)
                w.write(conns[topic], ns + 1000, serialize_message(msg))
            if k % PER_CHUNK == PER_CHUNK - 1:
                flush_writer(w)
    return next(bag.glob('*.mcap'))


def chunks(path):
    from mcap.reader import make_reader
    with open(path, 'rb') as f:
        return make_reader(f).get_summary().chunk_indexes


def damage(path, offset, data):
    b = bytearray(path.read_bytes())
    b[offset:offset + len(data)] = data
    path.write_bytes(bytes(b))


def replay(bag, capsys):
    rc = replay_main([str(bag)] + [a for f in FILES for a in ('--params-file', f)])
    out = capsys.readouterr()
    return rc, out.out + out.err


def chunk_range(i):
    """Bag time (s) of the first and last message of chunk ``i``."""
    return (step_ns(i * PER_CHUNK) + 1000) * 1e-9, (step_ns((i + 1) * PER_CHUNK - 1) + 1000) * 1e-9


def assert_lost(text, lost_chunks):
    n = PER_CHUNK * len(lost_chunks)
    assert 'Traceback' not in text
    verdict = text.strip().splitlines()[-1]
    assert verdict.startswith('FAIL') and 'data lost in the bag' in verdict, text
    assert 'differ by up to' not in verdict
    for topic in TYPES:
        assert f'{topic} {n} messages' in verdict, text
        lines = [x for x in text.splitlines() if x.startswith(f'lost: {topic}: ')]
        assert sum(int(re.search(r': (\d+) messages lost', x)[1]) for x in lines) == n, text
        for x in lines:
            lo, hi = (float(v) for v in re.search(r'bag time ([\d.]+) to ([\d.]+) s', x).groups())
            assert any(chunk_range(i)[0] - 1e-9 <= lo and hi <= chunk_range(i)[1] + 1e-9
                       for i in lost_chunks) or (lo, hi) == pytest.approx(
                (chunk_range(min(lost_chunks))[0], chunk_range(max(lost_chunks))[1]))
    states = int(re.search(r'states (\d+)', text)[1])
    assert states == PER_CHUNK * (CHUNKS - len(lost_chunks))


def test_the_intact_bag_replays_exactly(tmp_path, capsys):
    bag = tmp_path / 'intact'
    write_run(bag)
    assert len(chunks(next(bag.glob('*.mcap')))) == CHUNKS
    rc, text = replay(bag, capsys)
    assert rc == 0 and text.strip().splitlines()[-1].startswith('PASS'), text
    with open_reader(bag) as r:
        assert lost_data(r) == []


def test_a_garbled_record_length_is_reported_as_lost_data(tmp_path, capsys):
    bag = tmp_path / 'length'
    path = write_run(bag)
    c = chunks(path)[2]
    buf = path.read_bytes()
    pos = c.chunk_start_offset + 9 + 8 + 8 + 8 + 4 + 4 + len(c.compression) + 8   # records
    seen = 0
    while True:                                 # walk to the 10th message record
        seen += buf[pos] == 0x05
        if seen == 10:
            break
        pos += 9 + int.from_bytes(buf[pos + 1:pos + 9], 'little')
    damage(path, pos + 1, (2**62 + 12345).to_bytes(8, 'little'))
    rc, text = replay(bag, capsys)
    assert rc == 1
    assert_lost(text, [2])


def test_an_overwritten_chunk_opcode_is_reported_as_lost_data(tmp_path, capsys):
    bag = tmp_path / 'opcode'
    path = write_run(bag)
    damage(path, chunks(path)[4].chunk_start_offset, b'\x0f')
    rc, text = replay(bag, capsys)
    assert rc == 1
    assert_lost(text, [4])
    assert 'damaged chunk at byte' in text


def test_a_zstd_chunk_that_does_not_decompress_is_reported(tmp_path, capsys):
    bag = tmp_path / 'zstd'
    path = write_run(bag, zstd=True)
    c = chunks(path)[1]
    assert c.compression == 'zstd'
    damage(path, c.chunk_start_offset + c.chunk_length // 2, b'\x55' * 40)
    rc, text = replay(bag, capsys)
    assert rc == 1
    assert_lost(text, [1])


def test_two_damaged_chunks_add_up_per_topic(tmp_path, capsys):
    bag = tmp_path / 'two'
    path = write_run(bag)
    cs = chunks(path)
    for i in (0, 3):   # garbage over the middle of each chunk's records
        damage(path, cs[i].chunk_start_offset + cs[i].chunk_length // 2, b'\xee' * 64)
    rc, text = replay(bag, capsys)
    assert rc == 1
    assert_lost(text, [0, 3])
    # the player's --info names the loss too
    out = subprocess.run([get_package_prefix('auv_depth_control') + '/lib/auv_depth_control/'
                          'player', '--info', str(bag)], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    assert sum(line.startswith('LOST /state: 60 messages lost') for line in
               out.stdout.splitlines()) == 2, out.stdout


@pytest.mark.parametrize('where', ['inside chunk 3', 'inside the summary',
                                   'one byte of the footer'])
def test_a_truncated_mcap_names_player_reindex_and_reindex_recovers(tmp_path, capsys, where):
    bag = tmp_path / 'trunc'
    path = write_run(bag)
    cs = chunks(path)
    size = path.stat().st_size
    cut = {'inside chunk 3': cs[3].chunk_start_offset + cs[3].chunk_length // 3,
           'inside the summary': cs[-1].chunk_start_offset + cs[-1].chunk_length
           + (size - cs[-1].chunk_start_offset - cs[-1].chunk_length) // 2,
           'one byte of the footer': size - 1}[where]
    path.write_bytes(path.read_bytes()[:cut])
    with pytest.raises(BagError, match=re.escape(f'`player --reindex {bag}`')):
        with open_reader(bag):
            pass
    rc, text = replay(bag, capsys)
    assert rc == 2 and 'Traceback' not in text
    assert len(text.strip().splitlines()) == 1 and f'player --reindex {bag}' in text, text
    kept = reindex(bag)
    complete = 3 if where == 'inside chunk 3' else CHUNKS
    assert kept == 3 * PER_CHUNK * complete
    with open_reader(bag) as r:
        assert lost_data(r) == [] and r.message_count == kept


def test_one_flipped_byte_inside_a_message_is_caught_by_the_chunk_crc(tmp_path, capsys):
    bag = tmp_path / 'flip'
    path = write_run(bag)
    c = chunks(path)[5]
    b = bytearray(path.read_bytes())
    at = c.chunk_start_offset + c.chunk_length - 30     # inside the chunk's last message
    b[at] ^= 0x10
    path.write_bytes(bytes(b))
    rc, text = replay(bag, capsys)
    assert rc == 1
    assert_lost(text, [5])
    assert 'checksum mismatch' in text


def test_a_damaged_message_index_loses_nothing_when_the_chunk_is_intact(tmp_path, capsys):
    bag = tmp_path / 'index'
    path = write_run(bag)
    c = chunks(path)[2]
    off = min(c.message_index_offsets.values())
    damage(path, off + 9 + 6, b'\xff' * 16)       # the first entry: log time and offset
    rc, text = replay(bag, capsys)
    assert rc == 0 and 'lost' not in text, text
