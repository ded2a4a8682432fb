"""cdr_encode.encoder against rclpy's own serialization: for random messages of the types
the nodes publish (and others with every field kind it writes), encode(m) has the bytes of
serialize_message(m) (whose buffer may run on past the message's end) except the alignment
padding (zero here, whatever Fast CDR's buffer held there), and deserializes to m;
a publisher that sends it raw is received as m by a typed subscription."""

import importlib.util
import math
import os
import random
import time

from builtin_interfaces.msg import Time
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Path
import pytest
import rclpy
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import BatteryState, Imu, JointState
from std_msgs.msg import Header

from auv_depth_control.cdr_encode import encoder, fast_publish
from auv_depth_control.runtime import CONTROL_QOS, make_executor
from auv_interfaces.msg import ControllerState, DepthPlaneState, DepthSetpoint, SternPlaneCommand

# test_cdr's random messages (every field kind, NaN, inf, unicode, empty sequences)
_spec = importlib.util.spec_from_file_location(
    '_test_cdr', os.path.join(os.path.dirname(__file__), 'test_cdr.py'))
_tc = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_tc)

TYPES = [DepthPlaneState, DepthSetpoint, SternPlaneCommand, ControllerState, JointState, Clock,
         Header, Time, TwistStamped, Path, BatteryState]


@pytest.mark.parametrize('cls', TYPES, ids=lambda c: c.__name__)
def test_encode_equals_rclpy_serialization(cls):
    enc = encoder(cls)
    assert enc is not None
    rng = random.Random(20261218 + len(cls.__name__))
    for _ in range(300):
        m = _tc._random(cls, rng)
        ref, got = serialize_message(m), enc(m)
        # rmw_fastrtps sizes its buffer by an estimate that counts the alignment of an empty
        # sequence's elements: its bytes can run past the end of the message (not read)
        assert len(ref) - 8 * 4 <= len(got) <= len(ref)
        # where they differ it is padding: zero here, not initialized by the serializer
        assert all(g == 0 for g, r in zip(got, ref) if g != r)
        _tc._same(deserialize_message(got, cls), deserialize_message(ref, cls))
        _tc._same(deserialize_message(got, cls), m)


def test_padding_positions_are_the_serializers():
    """A message whose padding the serializer must insert (a bool then a double, a string of
    each length mod 4 then a double): the bytes are equal once Fast CDR's padding is zero,
    which it is in a fresh buffer; at least the lengths and the values always are."""
    enc = encoder(DepthPlaneState)
    for n in range(9):
        m = DepthPlaneState()
        m.header.frame_id = 'x' * n
        m.has_speed, m.speed, m.depth = True, 1.5, -2.25
        got = enc(m)
        assert len(got) == len(serialize_message(m))
        back = deserialize_message(got, DepthPlaneState)
        assert (back.header.frame_id, back.has_speed, back.speed, back.depth) == (
            'x' * n, True, 1.5, -2.25)


class _Pub:
    """What fast_publish uses of a publisher: msg_type and publish."""

    def __init__(self, msg_type):
        self.msg_type = msg_type

    def publish(self, msg):
        return msg


def test_unsupported_and_switch_off(monkeypatch):
    from auv_depth_control import cdr_encode
    assert encoder(Imu) is None   # fixed-size arrays (the covariances): published typed
    pub = _Pub(Imu)
    assert fast_publish(pub) == pub.publish
    monkeypatch.setattr(cdr_encode, '_cache', {})
    monkeypatch.setenv('AUV_FAST_CDR', '0')
    assert encoder(DepthPlaneState) is None
    pub = _Pub(DepthPlaneState)
    assert fast_publish(pub) == pub.publish


def test_raw_publication_is_received_typed():
    """Over DDS: fast_publish sends the bytes, a typed subscription gets the message."""
    rclpy.init()
    try:
        node = rclpy.create_node('cdr_encode_test')
        pub = node.create_publisher(ControllerState, 'cdr_encode_cs', CONTROL_QOS)
        got = []
        node.create_subscription(ControllerState, 'cdr_encode_cs', got.append, CONTROL_QOS)
        ex = make_executor()
        ex.add_node(node)
        publish = fast_publish(pub)
        assert publish != pub.publish
        rng = random.Random(7)
        sent = [_tc._random(ControllerState, rng) for _ in range(20)]
        deadline = time.monotonic() + 10.0
        while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        for m in sent:
            publish(m)
        while len(got) < len(sent) and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        assert len(got) == len(sent)
        for a, b in zip(got, sent):
            _tc._same(a, b)
            if not any(isinstance(v, float) and math.isnan(v) for v in _tc._floats(b)):
                assert a == b
        ex.remove_node(node)
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
