"""cdr.decoder against rclpy's own serialization: for random messages of the types the nodes
exchange (and others with every field kind it reads), decode(serialize(m)) is a message of
the same classes whose serialization is the same bytes, and equal to deserialize_message's."""

import array
import math
import random
import struct

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Path
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import BatteryState, JointState
from std_msgs.msg import Header

from auv_depth_control.cdr import decoder, fast_callback
from auv_interfaces.msg import ControllerState, DepthPlaneState, DepthSetpoint, SternPlaneCommand

TYPES = [DepthPlaneState, DepthSetpoint, SternPlaneCommand, ControllerState, JointState, Clock,
         Header, Time, TwistStamped, Path, BatteryState]
_INT = {'int8': (-2**7, 2**7 - 1), 'uint8': (0, 2**8 - 1), 'int16': (-2**15, 2**15 - 1),
        'uint16': (0, 2**16 - 1), 'int32': (-2**31, 2**31 - 1), 'uint32': (0, 2**32 - 1),
        'int64': (-2**63, 2**63 - 1), 'uint64': (0, 2**64 - 1)}
_CODES = {'double': 'd', 'float': 'f', 'int8': 'b', 'uint8': 'B', 'int16': 'h', 'uint16': 'H',
          'int32': 'i', 'uint32': 'I', 'int64': 'q', 'uint64': 'Q'}


def _double(rng):
    return rng.choice([0.0, -0.0, math.nan, math.inf, -math.inf, 5e-324, 1.7976931348623157e308,
                       rng.uniform(-1e6, 1e6), rng.gauss(0.0, 1.0)])


def _float32(rng):
    return struct.unpack('<f', struct.pack('<f', rng.uniform(-1e3, 1e3)))[0]


def _string(rng):
    return ''.join(rng.choice('ab z_/\u00e9\u4e2d\U0001f600') for _ in range(rng.choice(
        [0, 0, 1, 2, 3, 7, 40])))


def _value(t, rng, depth):
    from rosidl_parser import definition as d
    if isinstance(t, d.BasicType):
        n = t.typename
        if n == 'double':
            return _double(rng)
        if n == 'float':
            return _float32(rng)
        if n == 'boolean':
            return rng.random() < 0.5
        if n in _INT:
            return rng.randint(*_INT[n])
        if n == 'octet':
            return bytes([rng.randint(0, 255)])
        if n == 'char':
            return rng.choice('az')
        raise AssertionError(n)
    if isinstance(t, d.AbstractString):
        return _string(rng)
    if isinstance(t, d.NamespacedType):
        import importlib
        return _random(getattr(importlib.import_module('.'.join(t.namespaces)), t.name), rng,
                       depth + 1)
    if isinstance(t, d.AbstractSequence):
        k = rng.choice([0, 0, 1, 2, 5]) if depth < 3 else 0
        vt = t.value_type
        if isinstance(t, d.BoundedSequence):
            k = min(k, t.maximum_size)
        vals = [_value(vt, rng, depth) for _ in range(k)]
        if isinstance(vt, d.BasicType) and vt.typename in _CODES:
            return array.array(_CODES[vt.typename], vals)
        return vals
    raise AssertionError(t)


def _random(cls, rng, depth=0):
    m = cls()
    for name, t in zip(cls.get_fields_and_field_types(), cls.SLOT_TYPES):
        setattr(m, name, _value(t, rng, depth))
    return m


def _same(a, b):
    """Same classes all the way down and the same field values, bit for bit (NaN included).
    (Not the serialized bytes: the padding between fields is not initialized by the
    serializer, so two serializations of one message can differ there.)"""
    assert type(a) is type(b)
    assert a._check_fields == b._check_fields
    for name in type(a).get_fields_and_field_types():
        _same_value(getattr(a, name), getattr(b, name), name)


def _same_value(x, y, name):
    assert type(x) is type(y), (name, type(x), type(y))
    if hasattr(x, 'get_fields_and_field_types'):
        _same(x, y)
    elif isinstance(x, array.array):
        assert x.typecode == y.typecode and x.tobytes() == y.tobytes(), name
    elif isinstance(x, list):
        assert len(x) == len(y), name
        for u, v in zip(x, y):
            _same_value(u, v, name)
    elif isinstance(x, float):
        assert struct.pack('<d', x) == struct.pack('<d', y), (name, x, y)
    else:
        assert x == y, (name, x, y)


@pytest.mark.parametrize('cls', TYPES, ids=lambda c: c.__name__)
def test_decode_equals_rclpy_deserialization(cls):
    dec = decoder(cls)
    assert dec is not None
    rng = random.Random(20261217 + len(cls.__name__))
    for _ in range(300):
        m = _random(cls, rng)
        data = serialize_message(m)
        got = dec(data)
        ref = deserialize_message(data, cls)
        _same(got, ref)
        if not any(isinstance(v, float) and math.isnan(v) for v in _floats(ref)):
            assert got == ref
        again = serialize_message(got)   # and it serializes to a message that reads the same
        _same(deserialize_message(again, cls), ref)


def _floats(m):
    for name in type(m).get_fields_and_field_types():
        v = getattr(m, name)
        if hasattr(v, 'get_fields_and_field_types'):
            yield from _floats(v)
        elif isinstance(v, (list, array.array)):
            for x in v:
                if hasattr(x, 'get_fields_and_field_types'):
                    yield from _floats(x)
                else:
                    yield x
        else:
            yield v


def test_empty_sequences_before_aligned_fields():
    """An empty float64[] adds no padding: the next sequence's count follows at once."""
    dec = decoder(JointState)
    for pos, vel, eff in (([], [0.5], []), ([1.0], [], [2.0, 3.0]), ([], [], [7.0])):
        m = JointState(name=['a', ''], position=pos, velocity=vel, effort=eff)
        m.header.frame_id = 'abc'   # odd string length: the doubles after it need padding
        _same(dec(serialize_message(m)), deserialize_message(serialize_message(m), JointState))


def test_other_encapsulations_go_to_rclpy():
    dec = decoder(SternPlaneCommand)
    m = SternPlaneCommand(delta_s=0.25)
    m.header.stamp.sec = 3
    data = bytearray(serialize_message(m))
    assert bytes(data[:2]) == b'\x00\x01'
    # Big-endian CDR of the same message: rclpy's own path reads it (or refuses it, as rclpy).
    be = bytes([0, 0, 0, 0]) + bytes(data[4:8])[::-1] + bytes(data[8:12])[::-1] + \
        bytes(data[12:16])[::-1] + bytes(data[16:17]) + bytes(3) + bytes(data[20:28])[::-1]
    try:
        ref = deserialize_message(be, SternPlaneCommand)
    except Exception as e:   # noqa: BLE001 - then the decoder must raise the same way
        with pytest.raises(type(e)):
            dec(be)
    else:
        _same(dec(be), ref)


def test_unsupported_field_kinds_fall_back_to_a_typed_subscription(monkeypatch):
    from geometry_msgs.msg import PoseWithCovariance  # float64[36]: a fixed-size array
    assert decoder(PoseWithCovariance) is None
    assert decoder(DiagnosticArray) is None   # DiagnosticStatus.level is a byte
    fn = print
    assert fast_callback(PoseWithCovariance, fn) == (fn, False)
    cb, raw = fast_callback(SternPlaneCommand, lambda m: got.append(m))
    got = []
    assert raw
    cb(serialize_message(SternPlaneCommand(delta_s=-0.125)))
    assert got[0].delta_s == -0.125 and isinstance(got[0], SternPlaneCommand)
    monkeypatch.setenv('AUV_FAST_CDR', '0')
    assert decoder(SternPlaneCommand) is None


def test_a_decoded_message_publishes_as_the_original():
    """The decoded instance is a normal message: its fields can be set and it serializes."""
    m = _random(DepthPlaneState, random.Random(1))
    got = decoder(DepthPlaneState)(serialize_message(m))
    got.depth = 3.5
    got.header.stamp.nanosec = 7
    ref = deserialize_message(serialize_message(m), DepthPlaneState)
    ref.depth = 3.5
    ref.header.stamp.nanosec = 7
    _same(deserialize_message(serialize_message(got), DepthPlaneState), ref)


@pytest.mark.parametrize('cut', [0, 3, 4, 9, 20, -1])
def test_bytes_that_are_not_a_message_are_dropped_not_raised(cut):
    """A truncated or garbled sample (a hostile raw publisher can send any bytes): the
    callback is not called and nothing raises into the executor; a whole one still arrives."""
    good = serialize_message(DepthPlaneState(depth=3.0, has_speed=True, speed=1.5))
    got = []
    cb, raw = fast_callback(DepthPlaneState, got.append)
    assert raw
    cb(good[:cut])
    cb(b'\x00\x01\x00\x00' + bytes(range(7)))
    assert got == []
    cb(good)
    assert len(got) == 1 and got[0].depth == 3.0 and got[0].speed == 1.5
