"""player: replays a rosbag2 bag (sqlite3 or MCAP) with its recorded timing.

    player BAG [-r RATE] [-t TOPIC ...] [--remap OLD:=NEW ...] [-l] [--clock [HZ]]
               [--wait-for-subscribers S] [--delay S] [--ros-args ...]
    player --info BAG        # topics, types, counts, duration (what `ros2 bag info` shows)
    player --reindex BAG     # rebuild metadata.yaml / the MCAP summary after a kill -9

Each message goes out as the serialized bytes stored in the bag (``publisher.publish(bytes)``)
on a publisher made with the message class named by the topic's type, at bag time divided by
``--rate`` after the first message (steady clock). QoS: reliability and durability as the
recorded publishers offered them, keep-last ``--queue-depth``. ``--topics`` selects topics
(bag names); ``--remap /old:=/new`` renames them (``--ros-args -r`` works too). ``--loop``
starts over at the end. ``--clock`` publishes ``/clock`` from the bag timestamps: before every
message, and at HZ (default 40) in between; the bag's own ``/clock`` topic is then not replayed.
``--wait-for-subscribers S`` waits up to S s until every publisher has a subscriber; at the
end the player waits up to ``--ack-timeout`` (5 s) until reliable subscribers acknowledged
everything, so that no sample still being repaired is lost when the process exits.
A sqlite3 bag without metadata.yaml (killed recorder) plays from its .db3; a killed MCAP bag
needs ``--reindex`` first. A damaged MCAP chunk is not played: the player (and ``--info``)
names the messages it loses (topic, count, bag time range) on stderr.
"""

import sys
import threading
import time

import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import qos_profile_system_default
from rosgraph_msgs.msg import Clock

from auv_depth_control import cli
from auv_depth_control.bag.definitions import message_class
from auv_depth_control.bag.storage import (
    bag_summary,
    lost_data,
    open_reader,
    qos_from_rosbags,
    reindex,
)
from auv_depth_control.exceptions import BagError
from auv_depth_control.runtime import split_ros_args

__all__ = ['BagPlayer', 'main']


def _parse_remaps(items):
    remap = {}
    for item in items:
        old, sep, new = item.partition(':=')
        if not sep or not old or not new:
            raise ValueError(f'remap {item!r}: expected OLD:=NEW')
        remap[old] = new
    return remap


def _remap_item(text):
    """``OLD:=NEW`` with NEW a valid topic name (argparse type)."""
    old, sep, new = text.partition(':=')
    if not sep or not old or not new:
        raise cli.argparse.ArgumentTypeError(f'expected OLD:=NEW, got {text!r}')
    cli.ros_name('topic')(new)
    return text


class BagPlayer(Node):
    def __init__(self, bag, rate=1.0, topics=None, remap=None, loop=False, clock_hz=0.0,
                 queue_depth=100, node_name='player', **kwargs):
        super().__init__(node_name, **kwargs)
        if not rate > 0.0:
            raise ValueError(f'rate must be > 0, not {rate}')
        self.bag, self.rate, self.loop, self.clock_hz = bag, rate, loop, clock_hz
        self.remap = dict(remap or {})
        self.published = 0
        self._stop = threading.Event()
        self._pubs = {}          # bag topic -> publisher
        with open_reader(bag) as r:
            for lost in lost_data(r):
                self.get_logger().error(f'{bag}: {lost}')
            conns = [c for c in r.connections
                     if (topics is None or c.topic in topics)
                     and not (clock_hz > 0.0 and c.topic == '/clock')]
            if topics is not None and (missing := set(topics) - {c.topic for c in conns}):
                raise BagError(f'not in {bag}: {sorted(missing)}')
            for c in conns:
                if c.topic in self._pubs:
                    continue
                offered = [q for x in conns if x.topic == c.topic
                           for q in x.ext.offered_qos_profiles]
                name = self.remap.get(c.topic, c.topic)
                self._pubs[c.topic] = self.create_publisher(
                    message_class(c.msgtype), name, qos_from_rosbags(offered, queue_depth))
        self.topics = sorted(self._pubs)
        self.clock_pub = (self.create_publisher(Clock, '/clock', qos_profile_system_default)
                          if clock_hz > 0.0 else None)

    def stop(self):
        self._stop.set()

    def wait_for_subscribers(self, timeout):
        """True when every publisher has a matched subscription within ``timeout`` s."""
        end = time.monotonic() + timeout
        while not self._stop.is_set():
            if all(p.get_subscription_count() > 0 for p in self._pubs.values()):
                return True
            if time.monotonic() >= end:
                return False
            self._stop.wait(0.01)
        return False

    def wait_for_all_acked(self, timeout):
        """True when every subscriber acknowledged everything published (reliable topics),
        within ``timeout`` s in total: call before exiting, or late samples are lost."""
        end = time.monotonic() + timeout
        pubs = list(self._pubs.values()) + ([self.clock_pub] if self.clock_pub else [])
        return all(p.wait_for_all_acked(Duration(seconds=max(0.0, end - time.monotonic())))
                   for p in pubs)

    def _publish_clock(self, t_ns):
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(t_ns, 1_000_000_000)
        self.clock_pub.publish(msg)

    def _wait_until(self, wall, bag_t0, wall0):
        """Sleep until steady time ``wall``, publishing /clock at clock_hz meanwhile."""
        while not self._stop.is_set() and self.context.ok():
            now = time.monotonic()
            if now >= wall:
                return True
            step = wall - now
            if self.clock_pub is not None:
                step = min(step, 1.0 / self.clock_hz)
                self._publish_clock(bag_t0 + int((now - wall0) * self.rate * 1e9))
            self._stop.wait(min(step, 0.1))
        return False

    def play(self):
        """Play (the bag, or repeatedly with loop) in the calling thread; returns the number
        of messages published. Stops early on ``stop()`` or context shutdown."""
        while True:
            with open_reader(self.bag) as r:
                conns = [c for c in r.connections if c.topic in self._pubs]
                bag_t0 = wall0 = None
                for conn, t, data in r.messages(conns):
                    if bag_t0 is None:
                        bag_t0, wall0 = t, time.monotonic()
                    if not self._wait_until(wall0 + (t - bag_t0) * 1e-9 / self.rate,
                                            bag_t0, wall0):
                        return self.published
                    if self.clock_pub is not None:
                        self._publish_clock(t)
                    self._pubs[conn.topic].publish(data)
                    self.published += 1
            if not self.loop or self._stop.is_set() or bag_t0 is None:
                return self.published


def _parser():
    p = cli.ArgumentParser(prog='player', description=__doc__.split('\n\n')[0])
    p.add_argument('bag', type=cli.input_path, help='bag directory (or .db3 / .mcap file)')
    p.add_argument('-r', '--rate', type=cli.positive(1000.0), default=1.0,
                   help='playback rate factor (> 0, at most 1000)')
    p.add_argument('-t', '--topics', nargs='+', default=None, type=cli.ros_name('topic'),
                   help='bag topics to play')
    p.add_argument('--remap', nargs='+', default=[], metavar='OLD:=NEW', type=_remap_item,
                   help='publish bag topic OLD as NEW')
    p.add_argument('-l', '--loop', action='store_true', help='play again at the end')
    p.add_argument('--clock', nargs='?', type=cli.nonnegative(10000.0, 'Hz'), const=40.0,
                   default=0.0, metavar='HZ',
                   help='publish /clock from the bag time (default 40 Hz between messages)')
    p.add_argument('--queue-depth', type=cli.integer(1, 1_000_000), default=100,
                   help='publisher history depth')
    p.add_argument('--wait-for-subscribers', type=cli.nonnegative(86400.0, 's'), default=0.0,
                   metavar='S', help='wait up to S s for a subscriber on every topic before '
                   'playing')
    p.add_argument('--ack-timeout', type=cli.nonnegative(86400.0, 's'), default=5.0,
                   metavar='S',
                   help='at the end, wait up to S s until subscribers acknowledged everything')
    p.add_argument('--delay', type=cli.nonnegative(86400.0, 's'), default=0.0, metavar='S',
                   help='wait S s (e.g. for discovery) before playing')
    g = p.add_mutually_exclusive_group()
    g.add_argument('--info', action='store_true', help='print what the bag holds and exit')
    g.add_argument('--reindex', action='store_true',
                   help="rebuild the bag's metadata (after a killed recorder) and exit")
    return p


def main(args=None):
    argv = sys.argv if args is None else args
    own, ros_args = split_ros_args(argv)
    opts = _parser().parse_args(own)
    try:
        if opts.reindex:
            n = reindex(opts.bag)
            print(f'player: {opts.bag} reindexed: {n} messages')
            return 0
        if opts.info:
            with open_reader(opts.bag) as r:
                print(bag_summary(r))
            return 0
        remap = _parse_remaps(opts.remap)
    except (BagError, ValueError, OSError) as e:
        print(f'player: {e}', file=sys.stderr)
        return 2
    rclpy.init(args=ros_args)
    node = None
    try:
        node = BagPlayer(opts.bag, rate=opts.rate, topics=opts.topics, remap=remap,
                         loop=opts.loop, clock_hz=opts.clock, queue_depth=opts.queue_depth)
        if opts.wait_for_subscribers > 0.0 and not node.wait_for_subscribers(
                opts.wait_for_subscribers):
            node.get_logger().warn('not every topic has a subscriber: playing anyway')
        end = time.monotonic() + opts.delay
        while time.monotonic() < end and rclpy.ok():
            time.sleep(min(0.05, max(0.0, end - time.monotonic())))
        n = node.play()
        if rclpy.ok():
            if not node.wait_for_all_acked(opts.ack_timeout):
                node.get_logger().warn(f'not all acknowledged within {opts.ack_timeout} s')
            node.get_logger().info(f'published {n} messages')
        else:   # SIGINT / SIGTERM: rclpy shut the context down, its logger is gone
            print(f'player: stopped after {n} messages', file=sys.stderr)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (BagError, ValueError) as e:
        print(f'player: {e}', file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
