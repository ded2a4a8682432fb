"""A hostile source for the flood tests and ``tools/flood_study.py``:

    python flood_source.py RATE SECONDS [DELAY] [--kind KIND] [--topic TOPIC]

publishes at about RATE Hz for SECONDS (after waiting for a subscriber, then DELAY s), by a
tight ``publish`` of pre-serialized CDR bytes (no Python message per sample: one Python
process reaches about 20-40 kHz here). KIND:

- ``dup`` (default): one DepthPlaneState, all with ONE stamp (a duplicate flood);
- ``valid``: plausible samples with fresh stamps (the stamp patched into the bytes);
- ``stale``: stamps an hour old;
- ``garbage``: bytes that are no message at all;
- ``cmd``: SternPlaneCommand with fresh stamps and delta_s = 0.3 rad (on ``delta_s_cmd``).

Prints 'start', then the number sent and the seconds it took."""

import argparse
import os
import struct
import time

import rclpy
from rclpy.node import Node
from rclpy.serialization import serialize_message

from auv_depth_control.runtime import CONTROL_QOS
from auv_interfaces.msg import DepthPlaneState, SternPlaneCommand


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('rate', type=float)
    ap.add_argument('seconds', type=float)
    ap.add_argument('delay', type=float, nargs='?', default=1.0)
    ap.add_argument('--kind', default='dup', choices=('dup', 'valid', 'stale', 'garbage',
                                                      'cmd'))
    ap.add_argument('--topic', default=None)
    a = ap.parse_args()
    rclpy.init()
    node = Node(f'flood_source_{os.getpid()}')
    cls = SternPlaneCommand if a.kind == 'cmd' else DepthPlaneState
    topic = a.topic or ('delta_s_cmd' if a.kind == 'cmd' else 'state')
    pub = node.create_publisher(cls, topic, CONTROL_QOS)
    deadline = time.monotonic() + 20.0
    while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(a.delay)
    m = cls()
    m.header.stamp = node.get_clock().now().to_msg()
    m.header.frame_id = 'base_link_frd'
    if a.kind == 'cmd':
        m.delta_s = 0.3
    else:
        m.depth = 5.0
    if a.kind == 'stale':
        m.header.stamp.sec -= 3600
    data = bytearray(serialize_message(m))
    if a.kind == 'garbage':
        data = bytearray(os.urandom(len(data)))
    fresh = a.kind in ('valid', 'cmd')
    pack = struct.Struct('<iI').pack_into   # header.stamp at offset 4 (after the CDR header)
    print('start', flush=True)
    sent, t0 = 0, time.monotonic()
    batch = max(1, int(a.rate / 1000.0))    # samples between two looks at the clock
    period = 1.0 / a.rate
    blob = bytes(data)
    while True:
        now = time.monotonic()
        if now - t0 >= a.seconds:
            break
        if fresh:
            ns = time.time_ns()
            pack(data, 4, ns // 1_000_000_000, ns % 1_000_000_000)
            blob = bytes(data)
        for _ in range(batch):
            pub.publish(blob)
        sent += batch
        lag = t0 + sent * period - time.monotonic()
        if lag > 0.0:
            time.sleep(lag)
    print(sent, time.monotonic() - t0, flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()
