"""Bag storage for the bag tools (recorder, player, replay_check): QoS, flushing, reading and
recovery.

- Flushing: rosbags' writers keep everything pending until ``close()`` (sqlite3: one open
  transaction; MCAP: the current chunk in memory). ``flush_writer`` commits the transaction or
  closes the chunk, so a killed recorder leaves everything up to its last flush on disk.
- Recovery: ``open_reader`` reads a complete bag, or a sqlite3 bag without ``metadata.yaml``
  (killed writer) straight from its ``.db3`` after rolling back the hot journal.
  ``reindex`` (``player --reindex BAG``) rebuilds a complete bag (storage file + metadata.yaml)
  from the ``.db3`` or from the complete records of a truncated ``.mcap``.
"""

from binascii import crc32
from contextlib import contextmanager
import os
from pathlib import Path
import shutil
import sqlite3
import struct
import tempfile
from typing import NamedTuple

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import CompressionMode, Reader, StoragePlugin, Writer
from rosbags.rosbag2.metadata import parse_qos
from rosbags.rosbag2.storage_mcap import McapReader, McapWriter
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer

from auv_depth_control.bag.definitions import type_hash
from auv_depth_control.exceptions import BagError

__all__ = ['DEFAULT_TOPICS', 'EXPECTED_TYPES', 'STORAGES', 'ROS_DISTRO', 'close_writer',
           'raw_writer',
           'describe_connection', 'qos_to_rosbags', 'qos_from_rosbags',
           'checksum_chunks', 'flush_writer', 'storage_file', 'open_reader', 'Lost', 'lost_data',
           'check_mcap_chunks', 'scan_mcap', 'reindex', 'bag_summary',
           'read_lockstep_status', 'read_run_params', 'store_run_params']

# Topics of the autopilot; relative names resolve in the recorder's namespace.
DEFAULT_TOPICS = ('state', 'depth_setpoint', 'delta_s_cmd', 'controller_state',
                  '/diagnostics', '/clock')
# The type each default topic carries: subscribed at once, whatever the graph shows first.
EXPECTED_TYPES = {
    'state': 'auv_interfaces/msg/DepthPlaneState',
    'depth_setpoint': 'auv_interfaces/msg/DepthSetpoint',
    'delta_s_cmd': 'auv_interfaces/msg/SternPlaneCommand',
    'controller_state': 'auv_interfaces/msg/ControllerState',
    '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
    '/clock': 'rosgraph_msgs/msg/Clock',
}
STORAGES = {'sqlite3': StoragePlugin.SQLITE3, 'mcap': StoragePlugin.MCAP}
_EXT = {'.db3': 'sqlite3', '.mcap': 'mcap'}
_MCAP_MAGIC = b'\x89MCAP0\r\n'
_U16, _U32, _U64 = struct.Struct('<H'), struct.Struct('<I'), struct.Struct('<Q')


# -- QoS -------------------------------------------------------------------------------------
def _qos_time(duration):
    ns = duration.nanoseconds
    return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)


def qos_to_rosbags(profile):
    """rclpy QoSProfile -> rosbags Qos (what the bag stores as offered_qos_profiles)."""
    return Qos(QosHistory(int(profile.history)), profile.depth,
               QosReliability(int(profile.reliability)), QosDurability(int(profile.durability)),
               _qos_time(profile.deadline), _qos_time(profile.lifespan),
               QosLiveliness(int(profile.liveliness)),
               _qos_time(profile.liveliness_lease_duration),
               profile.avoid_ros_namespace_conventions)


def qos_from_rosbags(offered, depth):
    """Publisher QoS for replaying a topic: reliability and durability as recorded (reliable
    and transient-local only when every recorded publisher offered it), keep-last ``depth``."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    reliable = all(q.reliability != QosReliability.BEST_EFFORT for q in offered)
    latched = bool(offered) and all(q.durability == QosDurability.TRANSIENT_LOCAL
                                    for q in offered)
    return QoSProfile(
        depth=depth, history=HistoryPolicy.KEEP_LAST,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                    else DurabilityPolicy.VOLATILE))


# -- writing ---------------------------------------------------------------------------------
ROS_DISTRO = 'jazzy'


def _mcap_metadata(offered, digest):
    """An MCAP channel's metadata map as rosbag2 writes it: offered_qos_profiles and
    topic_type_hash."""
    from io import BytesIO

    from rosbags.rosbag2.storage_mcap import write_string
    bio = BytesIO()
    for key, value in (('offered_qos_profiles', offered), ('topic_type_hash', digest)):
        write_string(bio, key)
        write_string(bio, value)
    return bio.getvalue()


def _dump_qos(profiles):
    from io import StringIO

    from rosbags.rosbag2.metadata import dump_qos_v9
    from ruamel.yaml import YAML
    dumped = dump_qos_v9(list(profiles))
    if isinstance(dumped, str):
        return dumped
    stream = StringIO()
    yaml = YAML(typ='safe')
    yaml.default_flow_style = False
    yaml.dump(dumped, stream)
    return stream.getvalue().strip()


def describe_connection(writer, connection, offered_qos_profiles=None):
    """Complete what rosbags stores for ``connection`` the way rosbag2 does (rosbags 0.11
    internals): the MCAP channel's metadata gets ``topic_type_hash``; with
    ``offered_qos_profiles`` (rosbags Qos list) the connection's offered QoS is replaced (a
    publisher seen after the subscription was made). Returns the connection to write with."""
    def replace(obj, **changes):   # rosbags' records are NamedTuples or dataclasses
        if hasattr(obj, '_replace'):
            return obj._replace(**changes)
        import dataclasses
        return dataclasses.replace(obj, **changes)
    storage = writer.storage
    if offered_qos_profiles is not None:
        i = writer.connections.index(connection)
        connection = replace(connection, ext=replace(
            connection.ext, offered_qos_profiles=list(offered_qos_profiles)))
        writer.connections[i] = connection
        if isinstance(storage, Sqlite3Writer):
            storage.cursor.execute('UPDATE topics SET offered_qos_profiles = ? WHERE id = ?',
                                   (_dump_qos(offered_qos_profiles), connection.id))
    if isinstance(storage, McapWriter):
        for i, ch in enumerate(storage.channels):
            if ch.id == connection.id:   # the summary section is written from these
                storage.channels[i] = ch._replace(metadata=_mcap_metadata(
                    _dump_qos(connection.ext.offered_qos_profiles), connection.digest))
    return connection


_MCAP_MESSAGE = struct.Struct('<BQHIQQ')   # opcode 0x05, length, channel, sequence, times


def checksum_chunks(writer):
    """Make an MCAP writer store the CRC-32 of every chunk it closes from now on (rosbags
    0.11 writes 0, "no checksum"), so that a reader can tell a damaged chunk (``open_reader``
    reports its messages as lost) from an intact one. Idempotent; other storages: nothing."""
    storage = writer.storage
    if not isinstance(storage, McapWriter) or getattr(storage, '_crc_chunks', False):
        return
    close = storage.close_chunk

    def close_chunk():
        crc = crc32(storage.chunk.bio.getbuffer())
        start = storage.bio.tell()
        close()
        end = storage.bio.tell()
        storage.bio.seek(start + 9 + 24)     # opcode, length, start/end time, size: the CRC
        storage.bio.write(_U32.pack(crc))
        storage.bio.seek(end)
    storage.close_chunk = close_chunk
    storage._crc_chunks = True


def raw_writer(writer, connection):
    """``write(timestamp_ns, data)`` for one connection of an open rosbags Writer: the CDR
    bytes as the middleware delivered them go into the storage exactly as
    ``writer.write(connection, timestamp, data)`` puts them (same records, same counts, same
    metadata), without its per-call checks and temporary buffers (rosbags 0.11 internals;
    any other storage or per-message compression falls back to ``writer.write``)."""
    checksum_chunks(writer)
    storage, cid, counts = writer.storage, connection.id, writer.counts

    def _times(timestamp):   # the bag's start and duration (metadata.yaml)
        if timestamp < writer.min_timestamp:
            writer.min_timestamp = timestamp
        if timestamp > writer.max_timestamp:
            writer.max_timestamp = timestamp
    if isinstance(storage, McapWriter) and writer.compression_mode != CompressionMode.MESSAGE:
        stats, pack = storage.channel_stats, _MCAP_MESSAGE.pack

        def write(timestamp, data):
            if timestamp < storage.message_start_time:
                storage.message_start_time = timestamp
            if timestamp > storage.message_end_time:
                storage.message_end_time = timestamp
            stats[cid] += 1
            chunk = storage.chunk
            if timestamp < chunk.message_start_time:
                chunk.message_start_time = timestamp
            if timestamp > chunk.message_end_time:
                chunk.message_end_time = timestamp
            bio = chunk.bio
            chunk.msgs[cid].append((timestamp, bio.tell()))
            bio.write(pack(0x05, 22 + len(data), cid, 0, timestamp, timestamp))
            bio.write(data)
            counts[cid] += 1
            _times(timestamp)
            if bio.tell() > 2**20:
                storage.close_chunk()
        return write
    if isinstance(storage, Sqlite3Writer) and writer.compression_mode != CompressionMode.MESSAGE:
        execute = storage.cursor.execute
        sql = 'INSERT INTO messages (topic_id, timestamp, data) VALUES(?, ?, ?)'

        def write(timestamp, data):
            execute(sql, (cid, timestamp, data))
            counts[cid] += 1
            _times(timestamp)
        return write
    return lambda timestamp, data: writer.write(connection, timestamp, data)


def close_writer(writer):
    """``writer.close()`` with ``ros_distro: jazzy`` in the metadata (rosbags writes its own
    name there): metadata.yaml, the sqlite3 schema and metadata tables, the MCAP metadata."""
    checksum_chunks(writer)
    storage = writer.storage
    if storage is not None:
        if isinstance(storage, Sqlite3Writer):
            storage.cursor.execute('UPDATE schema SET ros_distro = ?', (ROS_DISTRO,))
        close = storage.close
        storage.close = lambda version, metadata: close(
            version, metadata.replace('ros_distro: rosbags', f'ros_distro: {ROS_DISTRO}'))
    writer.close()
    meta = Path(writer.metapath)
    if meta.is_file():
        text = meta.read_text()
        meta.write_text(text.replace('ros_distro: rosbags', f'ros_distro: {ROS_DISTRO}'))


def flush_writer(writer):
    """Put everything written so far on disk in a readable state (rosbags 0.11 internals:
    the sqlite3 transaction is committed; the MCAP chunk in memory is closed and written)."""
    checksum_chunks(writer)
    storage = writer.storage
    if isinstance(storage, Sqlite3Writer):
        storage.conn.commit()
    elif isinstance(storage, McapWriter):
        if storage.chunk.msgs:
            storage.close_chunk()
        storage.bio.flush()
    elif storage is not None:
        raise BagError(f'do not know how to flush {type(storage).__name__}')


# -- reading ---------------------------------------------------------------------------------
def storage_file(bag):
    """(storage file, storage id) of a bag directory, or of a .db3/.mcap file."""
    bag = Path(bag)
    if bag.is_file():
        if bag.suffix not in _EXT:
            raise BagError(f'{bag}: not a .db3 or .mcap file')
        return bag, _EXT[bag.suffix]
    if not bag.is_dir():
        raise BagError(f'{bag}: no such bag')
    files = [p for p in sorted(bag.iterdir()) if p.suffix in _EXT]
    if len(files) != 1:
        raise BagError(f'{bag}: expected one .db3 or .mcap file, found {len(files)}')
    return files[0], _EXT[files[0].suffix]


def _recover_sqlite(path):
    """Open the database read-write once: SQLite rolls back a hot journal left by a killed
    writer, so that the (immutable) rosbags reader sees exactly the committed rows."""
    con = sqlite3.connect(str(path))
    try:
        con.execute('SELECT count(*) FROM messages').fetchone()
    except sqlite3.DatabaseError as e:
        raise BagError(f'{path}: not a readable rosbag2 database: {e}') from None
    finally:
        con.close()


@contextmanager
def open_reader(bag):
    """An open rosbags Reader of a bag directory (or storage file).

    A sqlite3 bag without metadata.yaml (its recorder was killed) is read from its .db3: all
    rows committed by the last flush. A truncated MCAP needs ``reindex`` first.
    """
    bag = Path(bag)
    target = bag
    if bag.is_dir() and not (bag / 'metadata.yaml').exists():
        path, storage = storage_file(bag)
        if storage != 'sqlite3':
            raise BagError(f'{bag} has no metadata.yaml (recorder killed?): rebuild it with '
                           f'`player --reindex {bag}`')
        _recover_sqlite(path)
        target = path
    elif bag.suffix == '.db3':
        _recover_sqlite(bag)
    try:
        reader = Reader(target)
        reader.open()
    except FileNotFoundError as e:
        raise BagError(str(e)) from None
    except Exception as e:   # rosbags raises ReaderError and friends
        hint = ''
        if _is_mcap(bag):
            hint = (': a truncated or damaged MCAP (no valid summary or footer): rebuild it '
                    f'from its complete records with `player --reindex {_bag_dir(bag)}`')
        raise BagError(f'{bag}: cannot read ({str(e).rstrip(".")}){hint}') from None
    try:
        reader.lost = []
        inner = getattr(reader, 'storage', None)      # rosbags: bag reader, then its files
        for storage in getattr(inner, 'storages', [inner]):
            if isinstance(storage, McapReader):
                reader.lost += check_mcap_chunks(storage)
        yield reader
    finally:
        reader.close()


def _is_mcap(bag):
    try:
        return storage_file(bag)[1] == 'mcap'
    except BagError:
        return False


def _bag_dir(bag):
    bag = Path(bag)
    return bag.parent if bag.is_file() else bag


class Lost(NamedTuple):
    """Messages of one topic a damaged bag cannot deliver (bag time ns, inclusive)."""

    topic: str
    count: int
    start: int
    end: int
    why: str

    def __str__(self):
        return (f'{self.topic}: {self.count} messages lost, bag time {self.start * 1e-9:.9f} to '
                f'{self.end * 1e-9:.9f} s ({self.why})')


def lost_data(reader):
    """What an open reader (``open_reader``) found lost in its bag: [Lost], [] when intact."""
    return list(getattr(reader, 'lost', ()))


_MSG_HEAD = struct.Struct('<HIQQ')     # channel id, sequence, log time, publish time
_CHUNK_OPS = {0x03, 0x04, 0x05}        # schema, channel, message: what a chunk may hold


def _read_record(bio, offset, op):
    """The body of the record ``op`` at ``offset`` (ValueError when it is not there)."""
    bio.seek(offset)
    head = bio.read(9)
    if len(head) != 9 or head[0] != op:
        raise ValueError(f'no record 0x{op:02x} at byte {offset}')
    (length,) = _U64.unpack_from(head, 1)
    body = bio.read(length) if length < 1 << 40 else b''
    if len(body) != length:
        raise ValueError(f'record at byte {offset} runs past the end of the file')
    return body


def _index_entries(bio, chunk):
    """{channel id: [(log time, offset)]} from the chunk's message index records."""
    out = {}
    for cid, off in chunk.message_index_offsets.items():
        body = _read_record(bio, off, 0x07)
        if len(body) < 6 or _U16.unpack_from(body)[0] != cid:
            raise ValueError(f'message index at byte {off} is not channel {cid}')
        (n,) = _U32.unpack_from(body, 2)
        if n % 16 or 6 + n > len(body):
            raise ValueError(f'message index at byte {off} has a bad length')
        out[cid] = [_U64.unpack_from(body, 6 + i)[0:1] + _U64.unpack_from(body, 14 + i)
                    for i in range(0, n, 16)]
    return out


def _chunk_messages(bio, chunk, known):
    """{offset: (channel id, log time)} of the messages in the chunk; ValueError naming the
    damage when its records do not parse (sizes, compression, checksum, record lengths)."""
    from rosbags.rosbag2.storage_mcap import DECOMPRESSORS
    body = _read_record(bio, chunk.chunk_start_offset, 0x06)
    if 9 + len(body) != chunk.chunk_length:
        raise ValueError('chunk length differs from its index')
    _, _, usize, crc = struct.unpack_from('<QQQI', body)
    (clen,) = _U32.unpack_from(body, 28)
    compression = body[32:32 + clen].decode(errors='replace')
    (csize,) = _U64.unpack_from(body, 32 + clen)
    data = body[40 + clen:]
    if (compression, csize, usize) != (chunk.compression, chunk.compressed_size,
                                       chunk.uncompressed_size) or csize != len(data):
        raise ValueError('chunk header differs from its index')
    try:
        raw = DECOMPRESSORS[compression](data, usize)
    except Exception as e:   # noqa: BLE001 - lz4/zstd raise their own errors
        raise ValueError(f'{compression} data does not decompress: {e}') from None
    if len(raw) != usize:
        raise ValueError('decompressed size differs from the chunk header')
    if crc and crc32(raw) != crc:
        raise ValueError('checksum mismatch')
    found, pos = {}, 0
    while pos < len(raw):
        if pos + 9 > len(raw) or raw[pos] not in _CHUNK_OPS:
            raise ValueError(f'no valid record at chunk offset {pos}')
        (length,) = _U64.unpack_from(raw, pos + 1)
        if pos + 9 + length > len(raw):
            raise ValueError(f'record at chunk offset {pos} runs past the chunk')
        if raw[pos] == 0x05:
            if length < _MSG_HEAD.size:
                raise ValueError(f'message at chunk offset {pos} is too short')
            cid, _, log_time, _ = _MSG_HEAD.unpack_from(raw, pos + 9)
            if cid not in known:
                raise ValueError(f'message at chunk offset {pos} names no channel')
            found[pos] = (cid, log_time)
        pos += 9 + length
    return found


def check_mcap_chunks(storage):
    """Check every chunk of an open rosbags McapReader against its index (the chunk index
    and the message index records: how many messages of each channel, at which log times) and
    the summary's message counts. A chunk that does not parse, or does not hold as many
    messages of each channel as its index lists, is taken out of the reader (its records
    cannot be trusted) and its messages are returned as [Lost], by topic with their bag time
    range (from the message index, or the chunk's range when that is damaged too).
    Without chunk checksums (rosbags writes none) a changed byte inside a message's payload is
    not seen here: it shows when the message does not decode."""
    bio, topic = storage.bio, {cid: ch.topic for cid, ch in storage.channels.items()}
    lost, good, indexed = {}, [], {}

    def lose(chunk, cid, times, why):
        if not times:
            return
        key = (topic.get(cid, f'channel {cid}'), why)
        lo, hi = min(times), max(times)
        if not chunk.message_start_time <= lo <= hi <= chunk.message_end_time:
            lo, hi = chunk.message_start_time, chunk.message_end_time   # a damaged index
        n, lo0, hi0 = lost.get(key, (0, lo, hi))
        lost[key] = (n + len(times), min(lo, lo0), max(hi, hi0))

    for chunk in storage.chunks:
        try:
            entries = _index_entries(bio, chunk)
        except (ValueError, struct.error):
            entries = None          # the index is damaged: judge the chunk by its counts
        try:
            counts = {}
            for cid, _ in _chunk_messages(bio, chunk, topic).values():
                counts[cid] = counts.get(cid, 0) + 1
            if counts != {c: n for c, n in chunk.channel_count.items() if n}:
                raise ValueError('its messages differ from the counts of its index')
        except (ValueError, struct.error, UnicodeError) as e:
            why = f'damaged chunk at byte {chunk.chunk_start_offset}: {e}'
            if entries is None:
                for cid, n in chunk.channel_count.items():
                    lose(chunk, cid, [chunk.message_start_time] * (n - 1)
                         + [chunk.message_end_time], why + '; time range of the whole chunk')
            else:
                for cid, es in entries.items():
                    lose(chunk, cid, [t for t, _ in es], why)
            continue
        good.append(chunk)
        for cid, n in chunk.channel_count.items():
            indexed[cid] = indexed.get(cid, 0) + n
    stats = storage.statistics
    if stats is not None and storage.chunks:
        for cid, n in stats.channel_message_counts.items():
            counted = sum(c.channel_count.get(cid, 0) for c in storage.chunks)
            if n > counted:
                key = (topic.get(cid, f'channel {cid}'),
                       'counted in the summary but in no chunk of its index')
                lost[key] = (n - counted, stats.start_time, stats.end_time)
    storage.chunks[:] = good
    return [Lost(t, n, lo, hi, why) for (t, why), (n, lo, hi) in sorted(lost.items())]


def _complete_records(buf, start):
    """End offset of the last complete MCAP record in ``buf`` after ``start``."""
    pos = end = start
    while pos + 9 <= len(buf):
        (length,) = struct.unpack_from('<Q', buf, pos + 1)
        if pos + 9 + length > len(buf):
            break
        pos += 9 + length
        end = pos
    return end


def scan_mcap(path):
    """Schemas, channels and messages (file order) of every complete record of an MCAP file,
    also one whose writer was killed (no summary, no footer, a partial last chunk)."""
    from io import BytesIO

    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader
    buf = Path(path).read_bytes()
    if len(buf) < len(_MCAP_MAGIC) and _MCAP_MAGIC.startswith(buf):
        return {}, {}, []     # killed before its first flush
    if not buf.startswith(_MCAP_MAGIC):
        raise BagError(f'{path}: not an MCAP file')
    end = _complete_records(buf, len(_MCAP_MAGIC))
    schemas, channels, messages = {}, {}, []
    reader = StreamReader(BytesIO(buf[len(_MCAP_MAGIC):end]), skip_magic=True,
                          validate_crcs=True)
    try:
        for rec in reader.records:
            if isinstance(rec, Schema):
                schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                channels[rec.id] = rec
            elif isinstance(rec, Message):
                messages.append(rec)
    except McapError as e:
        if type(e).__name__ != 'EndOfFile':
            raise BagError(f'{path}: damaged MCAP record: {e}') from None
    return schemas, channels, messages


def _salvage(path, storage):
    """(connections as add_connection kwargs keyed by an id, [(id, timestamp, data)])."""
    conns, msgs = {}, []
    if storage == 'sqlite3':
        _recover_sqlite(path)
        with open_reader(path) as r:
            for c in r.connections:
                conns[c.id] = dict(topic=c.topic, msgtype=c.msgtype, msgdef=c.msgdef.data,
                                   rihs01=c.digest or type_hash(c.msgtype, c.msgdef.data),
                                   serialization_format=c.ext.serialization_format,
                                   offered_qos_profiles=c.ext.offered_qos_profiles)
            msgs = [(c.id, t, d) for c, t, d in r.messages()]
        return conns, msgs
    schemas, channels, messages = scan_mcap(path)
    for cid, ch in channels.items():
        sch = schemas.get(ch.schema_id)
        if sch is None:
            continue
        msgdef = sch.data.decode()
        conns[cid] = dict(topic=ch.topic, msgtype=sch.name, msgdef=msgdef,
                          rihs01=type_hash(sch.name, msgdef),
                          serialization_format=ch.message_encoding,
                          offered_qos_profiles=parse_qos(
                              ch.metadata.get('offered_qos_profiles', '')))
    msgs = [(m.channel_id, m.log_time, m.data) for m in messages if m.channel_id in conns]
    return conns, msgs


def reindex(bag):
    """Rebuild a complete bag in place (storage file + metadata.yaml) from what its storage
    file holds: for a killed recorder, everything up to its last flush. Returns the number of
    messages kept. Only for a bag no recorder is writing any more."""
    bag = Path(bag)
    path, storage = storage_file(bag)
    if not bag.is_dir():
        raise BagError(f'{bag}: reindex takes the bag directory')
    conns, msgs = _salvage(path, storage)
    tmpdir = Path(tempfile.mkdtemp(prefix='.reindex-', dir=bag.parent))
    try:
        new = tmpdir / bag.name
        with Writer(new, version=Writer.VERSION_LATEST,
                    storage_plugin=STORAGES[storage]) as w:
            out = {cid: w.add_connection(**kw) for cid, kw in conns.items()}
            for cid, t, data in msgs:
                w.write(out[cid], t, data)
        new_file, _ = storage_file(new)
        dst = bag / new_file.name
        os.replace(new_file, dst)
        if path != dst:
            path.unlink()
        os.replace(new / 'metadata.yaml', bag / 'metadata.yaml')
    finally:
        shutil.rmtree(tmpdir, ignore_errors=True)
    return len(msgs)


def bag_summary(reader):
    """Human-readable summary of an open reader (what `ros2 bag info` shows)."""
    ns = 1e-9
    empty = not reader.message_count
    lines = [f'duration: {reader.duration * ns:.3f} s',
             'start:    ' + ('n/a' if empty else f'{reader.start_time * ns:.9f} s'),
             f'messages: {reader.message_count}']
    for c in reader.connections:
        lines.append(f'  {c.topic}  [{c.msgtype}]  {c.msgcount} messages')
    lines += [f'LOST {lost}' for lost in lost_data(reader)]
    return '\n'.join(lines)


# -- what the run was: completeness and parameter files --------------------------------------
RUN_PARAMS_DIR = 'run_params'


def read_lockstep_status(bag):
    """(status, end ns) the recorder stored in the bag's metadata (``custom_data``):
    status 'complete', 'incomplete: <why>', or None (not a simulation-time lockstep run, or a
    bag without metadata.yaml: a killed recorder)."""
    meta = Path(bag) / 'metadata.yaml'
    if not meta.is_file():
        return None, None
    import yaml
    info = (yaml.safe_load(meta.read_text()) or {}).get('rosbag2_bagfile_information', {})
    custom = info.get('custom_data') or {}
    end = custom.get('lockstep_end')
    return custom.get('lockstep'), (int(end) if end is not None else None)


def store_run_params(bag, files):
    """Copy the run's parameter files (in the order they were given) into
    ``<bag>/run_params/`` as ``NN_<name>``; a bag reader ignores that folder."""
    dst = Path(bag) / RUN_PARAMS_DIR
    dst.mkdir(parents=True, exist_ok=True)
    for i, f in enumerate(files):
        shutil.copyfile(f, dst / f'{i:02d}_{Path(f).name}')
    return dst


def read_run_params(bag):
    """The run's parameter files stored with the bag: [(file name, YAML text)] in the order
    the nodes were given them (later files win), [] when none were stored."""
    src = Path(bag) / RUN_PARAMS_DIR
    if not src.is_dir():
        return []
    return [(p.name.split('_', 1)[1], p.read_text()) for p in sorted(src.iterdir())
            if p.is_file() and '_' in p.name]
