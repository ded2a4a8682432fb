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

``SourceTracker`` is the pure rule (tested directly); ``SourceProbe`` feeds it from raw
subscriptions with message info. rclpy 7.1.6's EventsExecutor cannot run a callback that takes
the message info (SystemError), so the probe has its own node on a SingleThreadedExecutor in
a daemon thread; the node's own callbacks only read the counts.
"""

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


class SourceProbe:
    """Counts the live publishers of ``topics`` ({name: (msg type, qos)}) of ``node``.

    ``on_change(topic, live)`` is called (from the probe's thread) when a topic's count of
    live writers changes. ``live(topic)`` reads the count now; ``destroy()`` stops it."""

    def __init__(self, node, topics, on_change=None, window=SOURCE_WINDOW,
                 clock=time.monotonic):
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        self.clock = clock
        self.on_change = on_change
        self._lock = threading.Lock()
        self.trackers = {t: SourceTracker(window) for t in topics}
        self._reported = {t: 0 for t in topics}
        ns = node.get_namespace()
        # use_global_arguments=False: a process started with `-r __node:=NAME` (what
        # `ros2 launch` passes for a Node's name) would give this helper the node's own
        # name, two nodes of one name in the graph (rcl warns "Publisher already registered").
        self.node = Node(f'{node.get_name()}_sources', namespace=ns, context=node.context,
                         start_parameter_services=False, use_global_arguments=False)
        for topic, (msg_type, qos) in topics.items():
            self.node.create_subscription(
                msg_type, node.resolve_topic_name(topic),
                lambda msg, info, t=topic: self._on(t, info), qos, raw=True)
        self.executor = SingleThreadedExecutor(context=node.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True,
                                        name=f'{node.get_name()} sources')
        self._thread.start()

    def _spin(self):
        while not self._stop.is_set() and self.node.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.1)
                self._check_expired()
            except Exception:   # noqa: BLE001 - the context went down under us: stop
                if self._stop.is_set() or not self.node.context.ok():
                    return
                raise

    def _on(self, topic, info):
        seq = info.get('publication_sequence_number') if isinstance(info, dict) else None
        with self._lock:
            n = self.trackers[topic].offer(seq, self.clock())
        self._report(topic, n)

    def _check_expired(self):
        for topic in self.trackers:
            self._report(topic, self.live(topic))

    def _report(self, topic, n):
        if n != self._reported[topic]:
            self._reported[topic] = n
            if self.on_change is not None:
                self.on_change(topic, n)

    def live(self, topic):
        with self._lock:
            return self.trackers[topic].live(self.clock())

    def destroy(self):
        self._stop.set()
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout=2.0)
        try:
            self.executor.remove_node(self.node)
            self.executor.shutdown(timeout_sec=0.0)
            self.node.destroy_node()
        except Exception:   # noqa: BLE001 - already torn down with the context
            pass
