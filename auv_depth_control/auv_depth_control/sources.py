"""How many publishers of a topic are alive, judged by what they send, not by the graph.

The ROS graph keeps the endpoint of a process killed with SIGKILL for the DDS participant's
lease duration (about 20 s with Fast DDS): counting graph publishers, a controller refused the
samples of a restarted plant for that long. Here a publisher is *live* while it has sent a
sample within ``window`` s (steady clock), and publishers are told apart by the DDS
publication sequence number of each sample (rmw ``publication_sequence_number``: per writer,
1, 2, 3, ... in the order written; rclpy 7.1.6 gives no publisher GID per message). A sample
continues the stream whose last number is the largest one below its own; a sample that
continues none (its number is not above any live stream's) is a new writer. So a second live
writer shows up with its first sample (two streams cannot share a number), and a dead one
stops counting ``window`` s after its last sample, whatever the graph says.

``SourceTracker`` is the pure rule (tested directly); ``SourceProbe`` feeds it from the message
info of the node's own subscriptions: ``probe.callback(topic, fn)`` is the subscription's
callback, which offers each sample's sequence number to the topic's tracker, then calls
``fn(msg)``. So a second writer counts from its first sample, before that sample is used,
and nothing else is needed per sample: no second node, executor or thread (an earlier probe
had a node and a SingleThreadedExecutor thread each, which woke for every sample and cost
more CPU than the whole lockstep step). An input subscribed TRANSIENT_LOCAL gets a VOLATILE
raw subscription that only counts (``probe.watch``): the history a latched subscription
receives on matching carries older sequence numbers and would look like a second writer.
Call ``check_expired()`` from a slow timer: it reports writers that went silent
(``on_change``).

Both executors pass the message info to it: the SingleThreadedExecutor calls a
message-and-info callback with ``(msg, info)``, rclpy 7.1.6's EventsExecutor with the one
tuple ``((msg, info),)`` (its HandleSubscriptionReady; a plain two-parameter callback fails
there with ``SystemError: null argument to internal routine``). The callback takes either form
and declares two parameters (``__signature__``) so that rclpy asks for the info.
"""

import inspect
import math
import threading
import time

__all__ = ['SOURCE_WINDOW', 'SourceProbe', 'SourceTracker']

SOURCE_WINDOW = 1.0   # s: a publisher that sent nothing for this long no longer counts


class _Stream:
    """One writer as seen from its samples."""

    __slots__ = ('seq', 'arrival', 'src', 'first', 'mark')

    def __init__(self, seq, now, src):
        self.seq, self.arrival, self.src, self.first = seq, now, src, now
        self.mark = None   # (seq, src, samples) at the end of a doubtful period

    def take(self, seq, now, src):
        self.seq, self.arrival, self.src = seq, now, src
        if self.mark is not None:
            self.mark[2] += 1

    def rate_since_mark(self):
        """Numbers per second of source time since the mark (None before 3 samples)."""
        m = self.mark
        if m is None or m[2] < 3 or self.src <= m[1]:
            return None
        return (self.seq - m[0]) / (self.src - m[1])


class SourceTracker:
    """Live writers of one topic from (publication sequence number, arrival) pairs, and which
    one is in use: the *incumbent*, the writer live for the longest time.

    Each writer numbers its samples 1, 2, 3, ... A sample continues the live writer whose last
    number is the largest below its own; a sample that continues none is a new writer. The
    numbers of two writers can cross (a fast rogue starting from 1 overtakes the incumbent),
    and near the crossing a sample could be either's. So ``offer`` says whether a sample may
    be used (``use``) by these rules, all of which refuse rather than risk:

    - only the incumbent's samples are used;
    - a jump in the incumbent's numbers while another writer is within ``JUMP`` numbers
      below is taken for that writer's (a fast writer whose lost samples jumped it past);
    - while another writer's last number is within ``NEAR`` of the incumbent's, the
      incumbent's samples are refused (doubtful: which stream is whose may swap there);
    - after such a doubtful period, the incumbent's samples are used again once the writer
      that keeps its label sends at the rate the incumbent had before (within a factor of
      2, over 3 samples); if another writer does and it does not, the labels are swapped.

    When the incumbent stops sending, the next oldest live writer takes over after the
    window (a restarted plant: its predecessor's window, then its own samples)."""

    NEAR = 8     # numbers: another writer this close to the incumbent makes it doubtful
    JUMP = 64    # numbers: a jump past a writer this close below is taken for that writer's

    def __init__(self, window=SOURCE_WINDOW):
        if not window > 0.0:
            raise ValueError(f'window: must be > 0, got {window}')
        self.window = float(window)
        self._streams = []        # live writers, oldest first: [0] is the incumbent
        self.unsupported = False  # the rmw gives no sequence numbers
        self.writers_seen = 0
        self.use = True           # the last sample offered may be used
        self.refused = 0          # samples offered and not to be used
        self.doubtful = 0         # incumbent samples refused while in doubt
        self.takeovers = 0        # times another writer became the incumbent
        self._next_expire = -math.inf
        self._rate = None         # the incumbent's numbers per second before any doubt
        self._rate_mark = None    # (seq, src) where that rate is measured from
        self._doubt = False       # a doubtful period: waiting for the rate to say who is who

    def offer(self, seq, now, src=None):
        """Record a sample (``src``: its source timestamp, s; the arrival when None); returns
        the number of live writers after it and sets ``use``."""
        if seq is None or seq <= 0:
            self.unsupported = True
            self.use = True
            return self.live(now)
        if src is None:
            src = now
        if now >= self._next_expire or (
                self._streams and now - self._streams[0].arrival > self.window):
            self._expire(now)   # every tenth of the window, and whenever the incumbent is old
        streams = self._streams
        best = second = None
        for s in streams:
            if s.seq < seq:
                if best is None or s.seq > best.seq:
                    best, second = s, best
                elif second is None or s.seq > second.seq:
                    second = s
        if best is None:
            streams.append(_Stream(seq, now, src))
            self.writers_seen += 1
            if len(streams) == 1:
                self._rate, self._rate_mark, self._doubt = None, (seq, src), False
            self.use = use = len(streams) == 1
            self.refused += not use
            return len(streams)
        inc = streams[0]
        jump = False
        if best is inc and seq > inc.seq + 1:
            if self._rate is not None and seq - inc.seq > max(
                    self.JUMP, 4.0 * self._rate * (src - inc.src)):
                # faster than the incumbent ever sent: a writer that started above it
                streams.append(_Stream(seq, now, src))
                self.writers_seen += 1
                self.use = False
                self.refused += 1
                return len(streams)
            # lost samples of the incumbent, or another writer jumping past it: in doubt
            jump = second is not None and seq - second.seq <= self.JUMP
        best.take(seq, now, src)
        use = best is inc
        if len(streams) == 1:
            self._doubt = False
            self._learn(inc)
        elif use or abs(best.seq - inc.seq) <= self.NEAR:
            # (the labels may swap in _judge: the sample is used only as the incumbent's)
            use = self._judge(inc, jump) and best is streams[0]
        self.use = use
        self.refused += not use
        return len(streams)

    def _learn(self, inc):
        """The incumbent's rate while it is alone (over at least a tenth of a second)."""
        m = self._rate_mark
        if m is None or inc.src - m[1] < 0.1:
            return
        r = (inc.seq - m[0]) / (inc.src - m[1])
        self._rate = r if self._rate is None else 0.5 * (self._rate + r)
        self._rate_mark = (inc.seq, inc.src)

    def _judge(self, inc, jump=False):
        """Whether the incumbent's sample may be used with other writers live."""
        near = jump or any(abs(s.seq - inc.seq) <= self.NEAR for s in self._streams[1:])
        if near:
            if not self._doubt:
                self._doubt = True
            for s in self._streams:
                s.mark = None
            self.doubtful += 1
            return False
        if not self._doubt:
            return True
        for s in self._streams:   # a doubtful period ended: who sends at the old rate?
            if s.mark is None:
                s.mark = [s.seq, s.src, 0]
        if self._rate is None:
            return False   # nothing to tell them apart by: refuse while several are live
        # Each writer's distance from the old rate (a factor, in log); the closest must be
        # within a factor of 2 and every other one farther by a factor of 1.5 at least.
        far = []
        for st in self._streams:
            r = st.rate_since_mark()
            if r is None:
                break   # not every writer has said its rate yet: wait
            far.append((abs(math.log(max(r, 1e-9) / self._rate)), st))
        else:
            far.sort(key=lambda x: x[0])
            if far[0][0] < math.log(2.0) and far[1][0] - far[0][0] > math.log(1.5):
                if far[0][1] is not inc:   # the labels had swapped: the old writer is this
                    self._streams.remove(far[0][1])
                    self._streams.insert(0, far[0][1])
                self._doubt = False
        if not self._doubt:
            for s in self._streams:
                s.mark = None
            return True
        self.doubtful += 1
        return False

    def _expire(self, now):
        self._next_expire = now + 0.1 * self.window
        first = self._streams[0] if self._streams else None
        self._streams = [s for s in self._streams if now - s.arrival <= self.window]
        if first is not None and self._streams and self._streams[0] is not first:
            self.takeovers += 1
            self._rate, self._rate_mark, self._doubt = None, (self._streams[0].seq,
                                                              self._streams[0].src), False
        if len(self._streams) == 1 and self._doubt:
            self._doubt = False

    def live(self, now):
        """Writers that sent within the window (0 when none sent or the rmw has no numbers)."""
        self._expire(now)
        return len(self._streams)

    def incumbent_since(self):
        """Arrival time of the in-use writer's first sample (None when none is live)."""
        return self._streams[0].first if self._streams else None


def _ignore(_msg):
    pass


_TWO = inspect.Signature([inspect.Parameter(n, inspect.Parameter.POSITIONAL_ONLY)
                          for n in ('msg', 'info')])


class _InfoCallback:
    """A subscription callback that offers each sample's info to the probe, then calls
    ``fn(msg)`` when the probe says so; called as ``(msg, info)`` or ``((msg, info),)`` (see
    the module's note)."""

    __signature__ = _TWO   # rclpy: a callback with the message info
    __slots__ = ('fn', 'offer')

    def __init__(self, offer, fn):
        self.offer, self.fn = offer, fn

    def __call__(self, *args):
        msg, info = args if len(args) == 2 else args[0]
        if self.offer(info):
            return self.fn(msg)
        return None


class SourceProbe:
    """Counts the live publishers of ``topics`` (names) from the message info of the node's
    own subscriptions, made with ``callback(topic, fn)``.

    ``on_change(topic, live)`` is called (in the thread that delivered the sample, or the one
    calling ``check_expired``) when a topic's count of live writers changes. ``live(topic)``
    reads the count now."""

    def __init__(self, topics, on_change=None, window=SOURCE_WINDOW, clock=time.monotonic):
        self.clock = clock
        self.on_change = on_change
        self._lock = threading.Lock()
        self.trackers = {t: SourceTracker(window) for t in topics}
        self._reported = {t: 0 for t in topics}

    def callback(self, topic, fn, exclusive=False, refused=None):
        """The subscription callback for ``topic``: counts its sample's writer, then
        ``fn(msg)``. ``exclusive``: only the in-use writer's samples reach ``fn`` (the
        others' are dropped before ``fn``: with a raw subscription before any decoding), and
        ``refused()`` is called for each dropped one."""
        tracker = self.trackers[topic]
        lock, clock, reported = self._lock, self.clock, self._reported

        def offer(info):
            try:
                seq = info['publication_sequence_number']
                src = info['source_timestamp'] * 1e-9 or None
            except (TypeError, KeyError):
                seq = src = None
            with lock:
                n = tracker.offer(seq, clock(), src)
                use = tracker.use
            if n != reported[topic]:
                self._report(topic, n)
            if use or not exclusive:
                return True
            if refused is not None:
                refused()
            return False
        return _InfoCallback(offer, fn)

    def watch(self, node, topic, msg_type, qos):
        """A raw subscription of ``node`` that only counts ``topic``'s writers (for an input
        whose own subscription is TRANSIENT_LOCAL: the history it receives on matching
        comes with older sequence numbers and would look like another writer; ``qos`` must
        be VOLATILE). Returns it (destroy it with the node's others)."""
        return node.create_subscription(msg_type, topic, self.callback(topic, _ignore), qos,
                                        raw=True)

    def check_expired(self):
        """Report the topics whose writers went silent (call it from a slow timer)."""
        for topic in self.trackers:
            n = self.live(topic)
            if n != self._reported[topic]:
                self._report(topic, n)

    def _report(self, topic, n):
        self._reported[topic] = n
        if self.on_change is not None:
            self.on_change(topic, n)

    def live(self, topic):
        with self._lock:
            return self.trackers[topic].live(self.clock())
