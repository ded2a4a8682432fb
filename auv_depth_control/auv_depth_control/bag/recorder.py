"""recorder: records topics into a rosbag2 bag (sqlite3 or MCAP) with the ``rosbags`` library.

    recorder [-o BAG] [-s mcap|sqlite3] [-t TOPIC ...] [--stamp receive|header]
             [--use-sim-time] [--flush-period S] [--queue-depth N] [--compression zstd]
             [--ros-args ...]

Default topics: ``state``, ``depth_setpoint``, ``delta_s_cmd``, ``controller_state`` (relative:
resolved in the node's namespace, ``--ros-args -r __ns:=/auv1``), ``/diagnostics`` and
``/clock``. The default topics are all subscribed at once at start, with the type each one
carries in the autopilot (``storage.EXPECTED_TYPES``), whatever the graph shows: a publisher
of another type on one of them is warned about (once per topic and type) and not recorded.
"Recording started" is logged once every wanted topic is subscribed. Other topics are
subscribed as soon as the ROS graph shows them (publisher or subscriber), polled every
``--discovery-period``, with the type from the graph. Subscriptions are raw (CDR bytes as they
arrived, no per-type code). The bag is rosbag2 format 9 (sqlite3 schema 4,
or MCAP with the ros2 profile) and stores each type's full ros2msg definition, nested types
included, and its RIHS01 hash (the publisher's, from the graph), so a reader without
auv_interfaces decodes it: checked with a rosbags typestore fed only from the bag and with
mcap + mcap-ros2-support (test/test_bags.py). ``ros2 bag`` itself is not available on this
machine; the format is the one rosbags writes for it.

QoS: reliable (best effort only when every publisher offers best effort), transient-local
when every publisher is, keep-last ``--queue-depth`` (1000) so that bursts wait in the reader
queue instead of being dropped; messages are written in the subscription callback, or, with
``BagRecorder(writer_thread=True)`` (MCAP; what ``compose`` uses), queued there as the bytes
and their bag time and written by a writer thread every ``WRITER_PERIOD`` (10 ms), so that
the executor's thread never waits on the storage (chunk writes, compression, disk). Flushes
and ``close`` write what is queued first; a write error in the thread stops the recording as
in the callback (``error``, and ``lockstep: incomplete`` with the reason). A topic
seen before it had publishers is subscribed reliable/volatile at once (so that a publisher's
first message is not missed) and subscribed again if its publishers turn out to offer best
effort only.

Lockstep handshake: the recorder publishes on ``recorder_progress`` (std_msgs/Header: its
node name, the last instant of which it wrote every lockstep message: ``state``, ``/clock``,
``depth_setpoint``, ``delta_s_cmd``, those of them it records) whenever that instant advances
and every ``--discovery-period``; the stamp is -1 s until each of its subscriptions is matched
with every publisher of its type that the graph shows, and each default topic but /diagnostics
with one publisher at least ("matched"). A simulation-time plant told to wait for it
(``sim.recorders``) starts only once it is matched and steps only while it keeps up (see
auv_plant_sim's plant_sim), so a sim-time run is recorded whole, or stopped with an ERROR.

Completeness: in a simulation-time run (``/clock`` or the plant's ``lockstep_end`` seen) the
bag's metadata (``custom_data``, metadata.yaml and the MCAP metadata record) says
``lockstep: complete`` only when the plant reported a complete run and every lockstep topic
holds every instant from 0 to its end, once at least; else ``lockstep: incomplete: <why>``
(the plant stopped the run, no end report, missing instants per topic). ``lockstep_end`` holds
the last instant (ns). ``storage.read_lockstep_status(bag)`` reads it back.

Write errors (disk full, file-size limit, I/O error): one line on stderr and in the ROS log
naming the bag and the reason, the bag closed as far as the storage allows (it opens: what was
flushed before is readable), exit status 1 at once.

Bag timestamp (``--stamp``): ``receive`` (default; ``header`` with ``--use-sim-time``) = the
reception time the middleware reports
(system clock); with ``--use-sim-time`` (= ``-p use_sim_time:=true``) = the node's ROS clock at
the callback, i.e. simulation time from ``/clock``. ``header`` = the message's own stamp when its
first field is a std_msgs/Header or builtin_interfaces/Time (``/clock`` included), receive time
for other types; in a simulation this makes bag time exactly sim time.

Closing: on SIGINT or SIGTERM (handlers of its own, not rclpy's, which would shut the context
down at once) ``main`` stops spinning, writes what the middleware has already delivered (the
callbacks ready now, no waiting for more: at most 0.2 s), then closes the bag: metadata.yaml,
MCAP summary and footer. Further signals are ignored while it closes. Library use:
``BagRecorder.close()`` (or ``destroy_node``); KeyboardInterrupt and ExternalShutdownException
also end ``main`` cleanly.

Loss after ``kill -9`` (nothing can run then): every message up to the last flush survives,
the ones after it are lost, i.e. at most ``--flush-period`` (default 0.5 s) of data:

- sqlite3: each flush commits the open transaction; the .db3 then holds all committed rows.
  There is no metadata.yaml: ``player``/``replay_check`` read the .db3 directly (opening it
  read-write once makes SQLite roll back the killed transaction's hot journal), and
  ``player --reindex BAG`` writes metadata.yaml (what ``ros2 bag reindex`` does on a ROS
  machine).
- mcap: each flush closes the current chunk and writes it with its message indexes; the file
  then lacks the summary and footer, which rosbags' reader requires: ``player --reindex BAG``
  rebuilds the file from every complete record (the partial last chunk, if any, is dropped).

Measured by test/test_bags.py (a 1 kHz stream, ``--flush-period 0.25``, kill -9, eight runs):
everything up to the last flush was kept, in both storages, as a gap-free prefix; the loss was
the last 100-190 ms of messages before the kill (a share of one flush period), once 340 ms on
a machine loaded well beyond its two cores (the flush timer ran late).
"""

from collections import deque
import datetime
import signal
import sqlite3
import sys
import threading
import time

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosbags.rosbag2 import CompressionFormat, CompressionMode, Writer, WriterError
from std_msgs.msg import Header

from auv_depth_control import cli
from auv_depth_control.bag.definitions import (
    has_leading_stamp,
    leading_stamp_ns,
    message_class,
    message_definition,
    type_hash,
)
from auv_depth_control.bag.storage import (
    close_writer,
    DEFAULT_TOPICS,
    describe_connection,
    EXPECTED_TYPES,
    flush_writer,
    qos_to_rosbags,
    raw_writer,
    STORAGES,
)
from auv_depth_control.cdr_encode import fast_publish
from auv_depth_control.exceptions import BagError
from auv_depth_control.runtime import CONTROL_QOS, LOCKSTEP_END_QOS, split_ros_args

__all__ = ['BagRecorder', 'main']
STAMPS = ('receive', 'header')
COMPRESSIONS = ('none', 'zstd')   # lz4: not written by rosbags
_WRITE_ERRORS = (OSError, sqlite3.Error, WriterError)


LOCKSTEP_CORE = ('state', '/clock', 'depth_setpoint', 'delta_s_cmd')   # one per instant
WRITER_PERIOD = 0.01   # s between the writer thread's batches (writer_thread=True)


class _LockstepTrack:
    """The instants (ns) one lockstep topic delivered: first, last, distinct count, period."""

    __slots__ = ('first', 'last', 'count', 'period', 'back')

    def __init__(self):
        self.first, self.last, self.count, self.period, self.back = None, -1, 0, None, 0

    def add(self, stamp):
        last = self.last
        if stamp == last:
            return   # a re-send
        if self.first is None:
            self.first = stamp
        elif stamp < last:
            self.back += 1   # time went back (a restarted simulation)
        elif self.period is None or stamp - last < self.period:
            self.period = stamp - last
        self.last = stamp
        self.count += 1

    def missing(self, period, end):
        """What is missing, in words ('' when nothing), for instants every ``period`` ns
        from 0 to ``end`` (ns; None: unknown)."""
        if self.count == 0:
            return 'no message'
        out = []
        if self.first != 0:
            out.append(f'starts at {self.first * 1e-9:.3f} s')
        if end is not None and self.last != end:
            out.append(f'ends at {self.last * 1e-9:.3f} s of {end * 1e-9:.3f} s')
        if self.back:
            out.append(f'time went back {self.back} times')
        elif period:
            expected = (self.last - self.first) // period + 1
            if expected > self.count:
                out.append(f'{expected - self.count} instants missing')
        return ', '.join(out)


class _Channel:
    """One recorded topic: its bag connection, how to stamp, its count."""

    def __init__(self, recorder, topic, type_name, connection, stamped):
        self.recorder, self.topic, self.type_name = recorder, topic, type_name
        self.connection, self.stamped = connection, stamped
        self.count = 0
        self.subscription = self.msg_class = self.track = self.write = None
        self.adapt_qos = False

    def __call__(self, data, info):   # two parameters: rclpy passes the MessageInfo
        self.recorder._write(self, data, info)


class BagRecorder(Node):
    def __init__(self, output, topics=DEFAULT_TOPICS, storage='mcap', stamp='receive',
                 flush_period=0.5, discovery_period=0.2, queue_depth=1000,
                 node_name='recorder', compression='none', writer_thread=False, **kwargs):
        super().__init__(node_name, **kwargs)
        if compression not in COMPRESSIONS:
            raise ValueError(f'compression must be one of {COMPRESSIONS}, not {compression!r}')
        if compression != 'none' and storage != 'mcap':
            raise ValueError('--compression: MCAP chunk compression only (-s mcap)')
        if storage not in STORAGES:
            raise ValueError(f'storage must be one of {sorted(STORAGES)}, not {storage!r}')
        if stamp not in STAMPS:
            raise ValueError(f'stamp must be one of {STAMPS}, not {stamp!r}')
        if flush_period <= 0.0 or discovery_period <= 0.0 or queue_depth < 1:
            raise ValueError('flush_period and discovery_period must be > 0, queue_depth >= 1')
        self.stamp = stamp
        self.output = output
        self.queue_depth = queue_depth
        self.wanted = {self.resolve_topic_name(t) for t in topics}
        self.expected = {self.resolve_topic_name(t): EXPECTED_TYPES[t] for t in topics
                         if t in EXPECTED_TYPES}
        self.channels = {}            # resolved topic name -> _Channel
        self.flushes = 0
        self.error = None             # the write error that stopped the recording
        self.started = False          # every wanted topic subscribed
        self._warned = set()
        self._failed = set()          # topics whose type cannot be recorded here
        self._state_topic = self.resolve_topic_name('state')
        self._lockstep = {t for t in self.expected if not t.endswith('/diagnostics')}
        self.matched = False          # every subscription matched with the graph's publishers
        self._polls = 0
        self._last_state_ns = 0       # the last instant every lockstep topic holds (ns)
        self._lock = {t: _LockstepTrack() for t in (self.resolve_topic_name(n) for n in
                                                    LOCKSTEP_CORE) if t in self.wanted}
        self._end = None              # (stamp ns, status) from the plant's lockstep_end
        self.writer = Writer(output, version=Writer.VERSION_LATEST,
                             storage_plugin=STORAGES[storage])
        if compression == 'zstd':   # each MCAP chunk zstd-compressed (rosbags: STORAGE mode)
            self.writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self.writer.open()
        # The writer thread (MCAP; see the module docstring): the subscription callbacks
        # queue (write, time, bytes) and the thread writes them every WRITER_PERIOD s.
        # Every access to the storage holds _storage_lock.
        self._storage_lock = threading.Lock()
        self._queue = self._thread = None
        if writer_thread and storage == 'mcap':
            self._queue, self._wake, self._stopping = deque(), threading.Event(), False
            self._thread = threading.Thread(target=self._writer_loop, name='bag writer',
                                            daemon=True)
            self._thread.start()
        self._sim = self._sim_time()   # use_sim_time is set at start, never at run time
        self.progress_pub = self.create_publisher(Header, 'recorder_progress', CONTROL_QOS)
        self._send_progress = fast_publish(self.progress_pub)   # once per step: CDR bytes
        self._progress_msg = Header(frame_id=self.get_fully_qualified_name())
        self.create_subscription(Header, 'lockstep_end', self._on_end, LOCKSTEP_END_QOS)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(discovery_period, self.discover, clock=steady)
        self.create_timer(flush_period, self.flush, clock=steady)
        self.get_logger().info(f'recording {sorted(self.wanted)} to {output} ({storage}, '
                               f'bag time: {stamp}{", sim time" if self._sim_time() else ""})')
        for topic, type_name in sorted(self.expected.items()):   # all at once, no graph wait
            self._try_subscribe(topic, type_name)
        self.discover()

    def _sim_time(self):
        return self.get_clock().ros_time_is_active

    @property
    def counts(self):
        return {t: c.count for t, c in self.channels.items()}

    @property
    def subscribed(self):
        return set(self.channels)

    def discover(self):
        """Subscribe to every wanted topic the graph now shows."""
        if self.writer is None:
            return
        for topic, types in self.get_topic_names_and_types():
            if topic in self.channels and self.channels[topic].adapt_qos:
                self._adapt_qos(self.channels[topic])
            if topic in self.channels:
                for t in types:
                    if t != self.channels[topic].type_name and (topic, t) not in self._warned:
                        self._warned.add((topic, t))
                        self.get_logger().warn(
                            f'{topic}: a publisher or subscriber uses {t}; recording '
                            f'{self.channels[topic].type_name} only (messages of {t} are '
                            'not in the bag)')
            if topic not in self.wanted or topic in self.channels or not types:
                continue
            if topic in self._failed:
                continue
            if len(types) > 1 and topic not in self._warned:
                self._warned.add(topic)
                self.get_logger().warn(f'{topic} has several types {types}: recording '
                                       f'{types[0]} only')
            self._try_subscribe(topic, types[0])
        if not self.started and self.wanted <= set(self.channels) | self._failed:
            self.started = True
            self.get_logger().info(f'recording started: {len(self.channels)} topics '
                                   'subscribed')
        # Matched: each subscription with every publisher of its type that the graph shows,
        # and each stamped autopilot topic with one at least (this recorder's graph may not
        # show a publisher that the plant already sees).
        # Once matched, checked again every tenth poll only (a graph query per topic each
        # time: a cost per step in a fast lockstep run, for nothing the plant still uses).
        self._polls += 1
        if self.matched and self._polls % 10:
            self._progress()
            return
        matched = all(ch.subscription.get_publisher_count() >= max(
            topic in self._lockstep, sum(p.topic_type == ch.type_name
                                         for p in self.get_publishers_info_by_topic(topic)))
            for topic, ch in self.channels.items())
        if matched and not self.matched:
            self.get_logger().info('matched with every publisher in the graph')
        self.matched = matched
        self._progress()

    def _progress(self):
        """Tell a simulation-time plant how far the bag is (see the module docstring)."""
        m = self._progress_msg   # reused: only the stamp changes
        if self.matched:
            m.stamp.sec, m.stamp.nanosec = divmod(self._last_state_ns, 1_000_000_000)
        else:
            m.stamp.sec, m.stamp.nanosec = -1, 0
        self._send_progress(m)

    def _on_end(self, msg):
        self._end = (msg.stamp.sec * 1_000_000_000 + msg.stamp.nanosec, msg.frame_id)
        self._progress()

    def lockstep_status(self):
        """'complete', 'incomplete: <why>' or None (not a simulation-time run)."""
        tracks = self._lock
        if self._end is None and not self._sim_run():
            return None
        why = [self.error] if self.error is not None else []   # queued, not written
        if self._end is None:
            why.append('no end of run reported by the plant (stopped early, or the recording '
                       'stopped before the end)')
        elif self._end[1] != 'complete':
            why.append(f'the plant: {self._end[1]}')
        period = min((k.period for k in tracks.values() if k.period), default=None)
        end = self._end[0] if self._end is not None else None
        for topic, k in sorted(tracks.items()):
            missing = k.missing(period, end)
            if missing:
                why.append(f'{topic}: {missing}')
        return 'incomplete: ' + '; '.join(why) if why else 'complete'

    def _sim_run(self):
        clock = self._lock.get('/clock')
        return clock is not None and clock.count > 0

    def _try_subscribe(self, topic, type_name):
        try:
            self._subscribe(topic, type_name)
        except BagError as e:   # type not installed here, no definition found
            self._failed.add(topic)
            self.get_logger().error(f'cannot record {topic}: {e}')

    def _qos_for(self, pubs):
        """Subscription QoS matching the publishers' offers (reliable when none yet)."""
        best_effort = bool(pubs) and all(
            p.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for p in pubs)
        latched = bool(pubs) and all(
            p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in pubs)
        return QoSProfile(
            depth=self.queue_depth, history=HistoryPolicy.KEEP_LAST,
            reliability=(ReliabilityPolicy.BEST_EFFORT if best_effort
                         else ReliabilityPolicy.RELIABLE),
            durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                        else DurabilityPolicy.VOLATILE))

    def _subscribe(self, topic, type_name):
        pubs = [p for p in self.get_publishers_info_by_topic(topic) if p.topic_type == type_name]
        ends = pubs or [s for s in self.get_subscriptions_info_by_topic(topic)
                        if s.topic_type == type_name]
        msgdef = message_definition(type_name)
        msg_class = message_class(type_name)
        digest = next((str(e.topic_type_hash) for e in ends
                       if str(e.topic_type_hash).startswith('RIHS01_')), None)
        if digest is None:
            digest = type_hash(type_name, msgdef)
        with self._storage_lock:
            conn = describe_connection(self.writer, self.writer.add_connection(
                topic, type_name, msgdef=msgdef, rihs01=digest,
                offered_qos_profiles=[qos_to_rosbags(p.qos_profile) for p in pubs]))
        ch = _Channel(self, topic, type_name, conn,
                      self.stamp == 'header' and has_leading_stamp(msgdef))
        ch.track = self._lock.get(topic) if has_leading_stamp(msgdef) else None
        ch.write = raw_writer(self.writer, conn)   # the CDR bytes straight into the storage
        ch.msg_class = msg_class
        ch.adapt_qos = not pubs   # no offer known yet: look again when publishers appear
        ch.subscription = self.create_subscription(msg_class, topic, ch, self._qos_for(pubs),
                                                   raw=True)
        self.channels[topic] = ch
        self.get_logger().info(f'subscribed {topic} [{type_name}]')

    def _adapt_qos(self, ch):
        """The topic was subscribed (reliable, volatile) before it had publishers: once they
        appear, subscribe again if they offer best effort only (a reliable subscription
        would not match them)."""
        pubs = [p for p in self.get_publishers_info_by_topic(ch.topic)
                if p.topic_type == ch.type_name]
        if not pubs:
            return
        ch.adapt_qos = False
        if self.writer is not None and self.error is None:   # the offers, now known
            try:
                with self._storage_lock:
                    ch.connection = describe_connection(
                        self.writer, ch.connection,
                        [qos_to_rosbags(p.qos_profile) for p in pubs])
            except _WRITE_ERRORS as e:
                self._fail(e)
        qos = self._qos_for(pubs)
        if qos.reliability != ReliabilityPolicy.BEST_EFFORT:
            return   # reliable and volatile match every other offer
        qos.durability = DurabilityPolicy.VOLATILE   # no replay of what was recorded already
        self.destroy_subscription(ch.subscription)
        ch.subscription = self.create_subscription(ch.msg_class, ch.topic, ch, qos, raw=True)
        self.get_logger().info(f"re-subscribed {ch.topic} with the publishers' QoS")

    def _write(self, ch, data, info):
        """One message as the middleware delivered it (CDR bytes) into the bag."""
        if self.error is not None or self.writer is None:
            return
        stamp = None
        if ch.stamped or ch.track is not None:
            try:
                stamp = leading_stamp_ns(data)
            except BagError:
                pass
        if ch.stamped and stamp is not None:
            t = stamp
        elif self._sim:
            t = self.get_clock().now().nanoseconds
        else:
            t = info['received_timestamp']
        if self._queue is not None:
            self._queue.append((ch.write, t, data))   # the writer thread writes it
        else:
            try:
                ch.write(t, data)
            except _WRITE_ERRORS as e:
                self._fail(e)
                return
        ch.count += 1
        if ch.track is not None and stamp is not None:
            ch.track.add(stamp)
            held = min(k.last for k in self._lock.values())
            if held != self._last_state_ns and held >= 0:
                self._last_state_ns = held
                self._progress()

    def _write_queued(self):
        """Write what the callbacks queued, in their order (holding the storage lock)."""
        q = self._queue
        with self._storage_lock:
            if self.error is not None or self.writer is None:
                q.clear()
                return
            try:
                while q:
                    write, t, data = q.popleft()
                    write(t, data)
            except _WRITE_ERRORS as e:
                q.clear()
                self._fail(e)

    def _writer_loop(self):
        while True:
            stopping = self._stopping   # read first: what was queued before it is written
            self._write_queued()
            if stopping or self.error is not None:
                return
            self._wake.wait(WRITER_PERIOD)
            self._wake.clear()

    def _stop_writer(self):
        if self._thread is not None:
            self._stopping = True
            self._wake.set()
            self._thread.join()
            self._thread = None

    def _fail(self, e):
        reason = ' '.join(str(e).split()) or type(e).__name__
        self.error = f'cannot write {self.output}: {reason}'
        self.get_logger().error(f'{self.error}; recording stopped')

    def drain(self, executor, limit=0.2):
        """Write what the middleware has already delivered (the callbacks ready now, at
        most ``limit`` s) before the bag closes; no waiting for more."""
        start = time.monotonic()
        idle = 0
        while idle < 3 and time.monotonic() - start < limit and self.error is None:
            total = sum(self.counts.values())
            executor.spin_once(timeout_sec=0.0)
            idle = idle + 1 if sum(self.counts.values()) == total else 0

    def flush(self):
        """Make everything received so far survive a kill -9."""
        if self._queue is not None:
            self._write_queued()   # what the writer thread has not taken yet, then the flush
        if self.writer is not None and self.error is None:
            try:
                with self._storage_lock:
                    flush_writer(self.writer)
            except _WRITE_ERRORS as e:
                self._fail(e)
                return
            self.flushes += 1

    def close(self):
        """Close the bag (metadata.yaml, MCAP summary); idempotent. After a write error
        it closes as far as the storage allows (a sqlite3 bag then opens from its .db3)."""
        self._stop_writer()   # everything queued is written first
        writer, self.writer = self.writer, None
        if writer is None:
            return
        status = self.lockstep_status()
        if status is not None:
            writer.set_custom_data('lockstep', status)
            if self._end is not None:
                writer.set_custom_data('lockstep_end', str(self._end[0]))
            log = self.get_logger().info if status == 'complete' else self.get_logger().error
            log(f'bag {self.output}: lockstep {status}')
        try:
            close_writer(writer)
        except _WRITE_ERRORS as e:
            if self.error is None:
                self._fail(e)
            self.get_logger().error(f'bag {self.output} not closed completely: '
                                    f'{" ".join(str(e).split())}')
            return
        total = sum(c.count for c in self.channels.values())
        self.get_logger().info(f'bag closed: {total} messages '
                               + ', '.join(f'{t}: {c.count}' for t, c in
                                           sorted(self.channels.items())))

    def destroy_node(self):
        self.close()
        return super().destroy_node()


def _parser():
    p = cli.ArgumentParser(prog='recorder', description=__doc__.split('\n\n')[0])
    p.add_argument('-o', '--output', type=cli.new_dir, help='bag directory to create '
                   '(default rosbag2_YYYY_MM_DD-HH_MM_SS)')
    p.add_argument('-s', '--storage', choices=sorted(STORAGES), default='mcap',
                   help='mcap (default, as ros2 bag in Jazzy) or sqlite3')
    p.add_argument('-t', '--topics', nargs='+', default=list(DEFAULT_TOPICS),
                   type=cli.ros_name('topic'),
                   help='topics to record; relative names resolve in the node namespace')
    p.add_argument('--stamp', choices=STAMPS, default=None,
                   help='bag timestamp: reception time, or the message header stamp (default: '
                   'receive; header with --use-sim-time)')
    p.add_argument('--use-sim-time', action='store_true',
                   help='receive time from the ROS clock following /clock')
    p.add_argument('--flush-period', type=cli.positive(3600.0, 's'), default=0.5, metavar='S',
                   help='seconds between flushes to disk (bounds the loss on kill -9)')
    p.add_argument('--discovery-period', type=cli.positive(3600.0, 's'), default=0.2,
                   metavar='S', help='seconds between polls of the graph for new topics')
    p.add_argument('--compression', choices=COMPRESSIONS, default='none',
                   help='MCAP chunk compression (zstd; lz4 is not available in rosbags)')
    p.add_argument('--queue-depth', type=cli.integer(1, 1_000_000), default=1000, metavar='N',
                   help='subscription history depth')
    return p


def main(args=None):
    argv = sys.argv if args is None else args
    own, ros_args = split_ros_args(argv)
    opts = _parser().parse_args(own)
    output = opts.output or datetime.datetime.now().strftime('rosbag2_%Y_%m_%d-%H_%M_%S')
    # Own SIGINT/SIGTERM handlers instead of rclpy's (which shut the context down at once):
    # the loop below stops, takes what the middleware already holds, then closes the bag.
    rclpy.init(args=ros_args, signal_handler_options=SignalHandlerOptions.NO)
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, _frame: stop.append(signum))
    node = None
    try:
        overrides = ([Parameter('use_sim_time', Parameter.Type.BOOL, True)]
                     if opts.use_sim_time else [])
        stamp = opts.stamp or ('header' if opts.use_sim_time else 'receive')
        node = BagRecorder(output, topics=opts.topics, storage=opts.storage, stamp=stamp,
                           flush_period=opts.flush_period,
                           discovery_period=opts.discovery_period,
                           queue_depth=opts.queue_depth, compression=opts.compression,
                           parameter_overrides=overrides)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while not stop and rclpy.ok() and node.error is None:
            executor.spin_once(timeout_sec=0.1)   # Python runs the handler between spins
        if stop and node.error is None:
            node.get_logger().info(f'{signal.Signals(stop[0]).name}: closing the bag')
            node.drain(executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, OSError, WriterError, BagError) as e:   # bad option, bag exists, disk
        print(f'recorder: {e}', file=sys.stderr)
        return 2
    finally:
        # A further signal must not interrupt writing the metadata.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    if node is not None and node.error is not None:
        print(f'recorder: {node.error}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
