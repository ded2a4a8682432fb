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
import threading
import time

__all__ = ['SOURCE_WINDOW', 'SourceProbe', 'SourceTracker']

SOURCE_WINDOW = 1.0   # s: a publisher that sent nothing for this long no longer counts


class SourceTracker:
    """Live writers of one topic from (publication sequence number, arrival) pairs."""

    def __init__(self, window=SOURCE_WINDOW):
        if not window > 0.0:
            raise ValueError(f'window: must be > 0, got {window}')
        self.window = float(window)
        self._streams = []        # [last sequence number, last arrival] per live writer
        self.unsupported = False  # the rmw gives no sequence numbers
        self.writers_seen = 0

    def offer(self, seq, now):
        """Record a sample; returns the number of live writers after it."""
        if seq is None or seq <= 0:
            self.unsupported = True
            return self.live(now)
        self._expire(now)
        best = None
        for s in self._streams:
            if s[0] < seq and (best is None or s[0] > best[0]):
                best = s
        if best is None:
            self._streams.append([seq, now])
            self.writers_seen += 1
        else:
            best[0], best[1] = seq, now
        return len(self._streams)

    def _expire(self, now):
        self._streams = [s for s in self._streams if now - s[1] <= self.window]

    def live(self, now):
        """Writers that sent within the window (0 when none sent or the rmw has no numbers)."""
        self._expire(now)
        return len(self._streams)


def _ignore(_msg):
    pass


_TWO = inspect.Signature([inspect.Parameter(n, inspect.Parameter.POSITIONAL_ONLY)
                          for n in ('msg', 'info')])


class _InfoCallback:
    """A subscription callback that offers each sample's info to the probe, then calls
    ``fn(msg)``; called as ``(msg, info)`` or ``((msg, info),)`` (see the module's note)."""

    __signature__ = _TWO   # rclpy: a callback with the message info
    __slots__ = ('fn', 'offer')

    def __init__(self, offer, fn):
        self.offer, self.fn = offer, fn

    def __call__(self, *args):
        msg, info = args if len(args) == 2 else args[0]
        self.offer(info)
        return self.fn(msg)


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

    def callback(self, topic, fn):
        """The subscription callback for ``topic``: counts its sample's writer, then
        ``fn(msg)``."""
        tracker = self.trackers[topic]

        def offer(info):
            seq = info.get('publication_sequence_number') if isinstance(info, dict) else None
            with self._lock:
                n = tracker.offer(seq, self.clock())
            if n != self._reported[topic]:
                self._report(topic, n)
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
