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
stops counting ``window`` s after its last sample, whatever the graph says. The tracker also
says which writer's samples may be used (``SourceTracker.use``: the incumbent's, the writer
live for longest, when it can be told apart; see the class), and ``callback(..., exclusive=
True)`` drops the others' before the message is decoded, so a rogue's flood costs a few
microseconds per sample and never reaches ``fn``.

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
    """One writer as seen from its samples: its last four (number, source time)."""

    __slots__ = ('seq', 'arrival', 'src', 'first', 'ring', 'known')

    def __init__(self, seq, now, src):
        self.seq, self.arrival, self.src, self.first = seq, now, src, now
        self.ring = [(seq, src)]
        self.known = False   # resumed after a silence as a writer that was not the incumbent

    def take(self, seq, now, src):
        self.seq, self.arrival, self.src = seq, now, src
        ring = self.ring
        ring.append((seq, src))
        if len(ring) > 4:
            del ring[0]

    def step(self):
        """Its last step in numbers (1 before it has two samples): a writer whose reader
        loses samples advances in larger steps."""
        ring = self.ring
        return ring[-1][0] - ring[-2][0] if len(ring) > 1 else 1

    def sends_at(self, rate):
        """Whether its last samples came at ``rate`` (numbers per second of source time):
        the last step at most 3 times faster and the last three at most 1.5 times faster
        (a rogue's sample taken for the incumbent's is faster); slower by up to 10 and 4
        times (a writer whose timer a loaded machine delayed)."""
        ring = self.ring
        if len(ring) < 4:
            return False
        (s0, t0), (s2, t2), (s3, t3) = ring[0], ring[2], ring[3]
        if not (t3 > t2 and t3 > t0):
            return False
        last, three = (s3 - s2) / (t3 - t2), (s3 - s0) / (t3 - t0)
        return rate / 10.0 <= last <= 8.0 * rate and rate / 4.0 <= three <= 1.8 * rate


class SourceTracker:
    """Live writers of one topic from (publication sequence number, arrival) pairs, and which
    one is in use: the *incumbent*, the writer live for the longest time.

    Each writer numbers its samples 1, 2, 3, ... A sample continues the live writer whose last
    number is the largest below its own; a sample that continues none is a new writer. The
    numbers of two writers can cross (a fast rogue starting from 1 overtakes the incumbent),
    and near the crossing a sample could be either's. So ``offer`` says whether a sample may
    be used (``use``) by these rules, all of which refuse rather than risk:

    - only the incumbent's samples are used;
    - a jump of the incumbent's numbers by more than ``JUMP`` and faster than it ever sent
      (any such jump before its rate is known) is a new writer (one that started above it);
    - with other writers live, an incumbent sample is used only if no other writer's last
      number is within ``NEAR`` of it, and the incumbent's last four samples came at the
      rate it had while it was alone (``_Stream.sends_at``: not faster, and not much
      slower); a crossing that swapped which stream is whose is put right by that rate:
      when a sample could have continued two streams since the last relabel (a crossing
      happened: it is above both, within ``NEAR`` or two of its last steps of the lower),
      the incumbent's stream no longer sends at it and exactly one other does, that one is
      the incumbent (without a crossing an incumbent whose timer a loaded machine delayed
      keeps its label);
    - with other writers live and no rate known yet (two from the start), nothing is used.

    When the incumbent stops sending, the next oldest live writer takes over after the
    window (a restarted plant: its predecessor's window, then its own samples), and is used
    once it sends at the old incumbent's rate, or after ``HOLD`` s alone.

    A writer that went silent is remembered for ``HOLD`` s: a sample that continues its
    numbers (and no live writer's) resumes it, as what it was. So after a silence of every
    writer longer than the window (the reader's process stalled, or the network), the
    incumbent resumes as the incumbent, and a writer that was not the incumbent is not used
    while the incumbent is remembered, whichever of them speaks first. A writer that
    continues no one's numbers (a restarted source, numbered from 1) is new, as before."""

    NEAR = 8     # numbers: another writer this close to the incumbent makes it doubtful
    JUMP = 64    # numbers: a jump of the incumbent up to this is never a new writer
    HOLD = 5.0   # s: a writer that took over at another rate is used after this alone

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
        self.relabels = 0         # crossings put right by the rate
        self._next_expire = -math.inf
        self._rate = None         # the incumbent's numbers per second while alone
        self._rate_mark = None    # (seq, src) where that rate is measured from
        self._inherited = None    # time of a takeover whose writer is not yet trusted
        self._gone = []           # (stream, was the incumbent): silent for under HOLD s
        self._ambiguous = False   # a sample could have continued two streams since the last
        #                           relabel: only then may a relabel put a swap right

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
        if second is not None and seq - second.seq <= max(self.NEAR, 2 * second.step()):
            self._ambiguous = True   # it could continue either: the labels may swap here
        inc = streams[0] if streams else None
        if best is inc and best is not None and seq > inc.seq + 1:
            if seq - inc.seq > max(self.JUMP, 0.0 if self._rate is None
                                   else 4.0 * self._rate * (src - inc.src)):
                best = None   # faster than the incumbent ever sent: a writer above it
        if best is None and (back := self._resumed(seq, src)) is not None:
            best, was_incumbent = back
            best.seq, best.arrival, best.src = seq, now, src
            best.ring = [(seq, src)]   # its rate is measured again after the silence
            if was_incumbent:
                streams.insert(0, best)
                best.known = False
                self._rate_mark = (seq, src)   # the silence is not a rate
            else:
                streams.append(best)
                best.known = any(inc for _, inc in self._gone)
            use = self._alone(best, now, seq, src) if len(streams) == 1 \
                else self._judge(best, now)
        elif best is None:
            streams.append(_Stream(seq, now, src))
            self.writers_seen += 1
            if len(streams) == 1:
                self._rate, self._rate_mark, self._inherited = None, (seq, src), None
            use = len(streams) == 1
        else:
            best.take(seq, now, src)
            if len(streams) == 1:
                use = self._alone(best, now, seq, src)
            else:
                use = self._judge(best, now)
        self.use = use
        self.refused += not use
        return len(streams)

    def _resumed(self, seq, src):
        """The remembered silent writer whose numbers ``seq`` continues (the largest below
        it, by at most what it could have sent since), as ``(stream, was the incumbent)``,
        taken out of the memory; None when it continues none."""
        best = None
        for g in self._gone:
            if g[0].seq < seq and (best is None or g[0].seq > best[0].seq):
                best = g
        if best is None:
            return None
        rate = self._rate if self._rate is not None else 1000.0
        if seq - best[0].seq > self.JUMP + 4.0 * rate * max(src - best[0].src, 0.0):
            return None
        self._gone.remove(best)
        return best

    def _alone(self, inc, now, seq, src):
        """A sample of the only live writer. After a takeover (the incumbent went silent while
        this one was live), or when the incumbent's stream stopped sending at its rate while
        others were live (a crossing may have handed it another writer's samples), it is
        used once it sends at the old incumbent's rate (a restarted plant), or after
        ``HOLD`` s alone (a source restarted at another rate): a rogue flood that outlived a
        stalled incumbent does not take the loop over at once. A writer that resumed after a
        silence as a non-incumbent is not used while the incumbent is remembered."""
        if inc.known:
            if any(was for _, was in self._gone):
                self.doubtful += 1
                return False
            inc.known = False
            self._inherited, self._rate_mark = now, (seq, src)   # a takeover from here
        if self._inherited is not None:
            if inc.sends_at(self._rate):
                self._inherited = None
            elif now - self._inherited < self.HOLD:
                self.doubtful += 1
                return False
            else:
                self._inherited, self._rate, self._rate_mark = None, None, (seq, src)
        self._learn(inc)
        return True

    def _learn(self, inc):
        """The incumbent's rate while it is alone (over at least a tenth of a second)."""
        m = self._rate_mark
        if m is None or inc.src - m[1] < 0.1:
            return
        r = (inc.seq - m[0]) / (inc.src - m[1])
        self._rate = r if self._rate is None else 0.5 * (self._rate + r)
        self._rate_mark = (inc.seq, inc.src)

    def _judge(self, got, now):
        """Whether a sample that continued ``got`` may be used with other writers live."""
        streams, rate = self._streams, self._rate
        if rate is None:
            return False
        inc = streams[0]
        if got is not inc:
            if not self._ambiguous or got.known or inc.sends_at(rate) \
                    or not got.sends_at(rate):
                return False
            if any(s is not got and s.sends_at(rate) for s in streams[1:]):
                return False
            streams.remove(got)   # the crossing swapped the streams: the incumbent is this
            streams.insert(0, got)
            self.relabels += 1
            self._ambiguous = False
            inc = got
        if any(abs(s.seq - inc.seq) <= self.NEAR for s in streams[1:]) \
                or not inc.sends_at(rate):
            self.doubtful += 1
            if self._inherited is None and not inc.sends_at(rate):
                # the incumbent's stream may carry another writer's samples now: alone
                # again, it is judged as after a takeover
                self._inherited = now
            return False
        self._inherited = None
        return True

    def _expire(self, now):
        self._next_expire = now + 0.1 * self.window
        first = self._streams[0] if self._streams else None
        live = [s for s in self._streams if now - s.arrival <= self.window]
        if len(live) < len(self._streams):
            self._gone += [(s, s is first) for s in self._streams if s not in live]
        if self._gone:
            self._gone = [g for g in self._gone if now - g[0].arrival <= self.HOLD]
        self._streams = live
        if first is not None and self._streams and self._streams[0] is not first:
            self.takeovers += 1
            new = self._streams[0]
            self._rate_mark = (new.seq, new.src)
            if self._rate is not None:
                self._inherited = now   # the old incumbent's rate judges the new one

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
