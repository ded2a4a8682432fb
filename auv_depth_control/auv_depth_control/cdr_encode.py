"""Serialize a message to the CDR bytes a publisher sends, without rclpy's per-message
conversion: the counterpart of ``cdr.py`` for publishing.

A typed ``publish(msg)`` converts the Python message to a C struct (a property getter per
field, each nested message's conversion function) and then serializes it: about 17 us of CPU
for a ControllerState on this machine, against about 7 us for ``publish(bytes)`` of the same
message (the middleware's own cost). ``encoder(cls)`` builds once per message type, from the
class's own field list (``SLOT_TYPES``), a function that reads the message's fields (its
``_field`` slots, as the rosidl conversion does after the setters checked them) and packs
them with ``struct``: ``encode(msg)`` returns the bytes ``rclpy.serialization
.serialize_message(msg)`` gives (plain little-endian CDR, XCDR1, the encapsulation header
0x00 0x01 0x00 0x00), with the alignment padding set to zero (Fast CDR's padding bytes are
whatever its buffer held: the bytes equal serialize_message's where it zeroes them).
test_cdr_encode.py checks every byte against serialize_message and decodes them back, for
random messages of the project's and the standard types.

A type with a field kind this module does not write (fixed-size arrays, bounded sequences
and strings, wide strings, char, byte) gets None from ``encoder``: publish it typed.
``AUV_FAST_CDR=0`` turns the fast path off here too. ``publisher_of(publisher)`` returns the
``publish`` to call for a publisher (raw with an encoder, else typed).
"""

import os
import struct
import sys

from auv_depth_control.cdr import _nested_class, _PRIM, field_layout

__all__ = ['encoder', 'fast_publish']

_ENCAPSULATION = b'\x00\x01\x00\x00'   # CDR little endian, no options
_cache = {}


class _Unsupported(Exception):
    pass


class _Builder:
    """Python source of one encoding function per message type."""

    def __init__(self):
        self.ns = {'_Z': tuple(bytes(n) for n in range(8)), '_swap': sys.byteorder != 'little'}
        self.funcs = {}   # class -> function name
        self.src = []
        self._structs = {}

    def pack(self, fmt):
        key = '<' + fmt
        if key not in self._structs:
            name = f'_p{len(self._structs)}'
            self.ns[name] = struct.Struct(key).pack
            self._structs[key] = name
        return self._structs[key]

    @staticmethod
    def _align(size):
        if size == 1:
            return []
        return [f'q = -o & {size - 1}', 'if q:', '    a(_Z[q])', '    o += q']

    def function(self, cls):
        if cls in self.funcs:
            return self.funcs[cls]
        from rosidl_parser import definition as d
        name = f'_enc{len(self.funcs)}'
        self.funcs[cls] = name
        body = ['a = p.append']
        for item in field_layout(cls):
            if isinstance(item, list):   # consecutive primitives of one size: one pack
                size = item[0][2]
                body.extend(self._align(size))
                fmt = ''.join(g[1] for g in item)
                body.append(f'a({self.pack(fmt)}({", ".join(f"m._{g[0]}" for g in item)}))')
                body.append(f'o += {size * len(item)}')
                continue
            field, t = item
            if type(t) is d.UnboundedString:
                body += self._string(f'm._{field}')
            elif isinstance(t, d.NamespacedType):
                body.append(f'o = {self.function(_nested_class(t))}(m._{field}, p, o)')
            elif type(t) is d.UnboundedSequence:
                body += self._sequence(f'm._{field}', t.value_type, d)
            else:
                raise _Unsupported(f'{cls.__name__}.{field}: {t}')
        body.append('return o')
        self.src.append(f'def {name}(m, p, o):\n' + ''.join(f'    {x}\n' for x in body))
        return name

    def _count(self, expr):
        return self._align(4) + [f'a({self.pack("I")}({expr}))', 'o += 4']

    def _string(self, expr, indent=''):
        # length with the terminating NUL, then the UTF-8 bytes and the NUL
        lines = [f's = {expr}.encode()'] + self._count('len(s) + 1') + [
            'a(s)', "a(b'\\x00')", 'o += len(s) + 1']
        return [indent + x for x in lines]

    def _sequence(self, expr, vt, d):
        lines = [f'v = {expr}'] + self._count('len(v)')
        if isinstance(vt, d.BasicType) and vt.typename in _PRIM and vt.typename != 'boolean':
            fmt, size = _PRIM[vt.typename]
            # numeric sequences are array.array of the field's type code (rosidl)
            lines += ['if v:'] + ['    ' + x for x in self._align(size)] + [
                '    if _swap:', '        v = v[:]', '        v.byteswap()',
                '    a(v.tobytes())', f'    o += len(v) * {size}']
        elif isinstance(vt, d.BasicType) and vt.typename == 'boolean':
            lines += ['a(bytes(1 if x else 0 for x in v))', 'o += len(v)']
        elif type(vt) is d.UnboundedString:
            lines += ['for e in v:'] + self._string('e', '    ')
        elif isinstance(vt, d.NamespacedType):
            fn = self.function(_nested_class(vt))
            lines += ['for e in v:', f'    o = {fn}(e, p, o)']
        else:
            raise _Unsupported(f'sequence of {vt}')
        return lines

    def build(self, cls):
        top = self.function(cls)
        exec(compile('\n'.join(reversed(self.src)), f'<cdr_encode {cls.__name__}>', 'exec'),
             self.ns)
        return self.ns[top]


def encoder(cls):
    """``encode(msg) -> bytes``: the serialized CDR of a ``cls`` message, or None when this
    module does not write every field of ``cls`` (or ``AUV_FAST_CDR=0``)."""
    if os.environ.get('AUV_FAST_CDR', '1') == '0':
        return None
    if cls in _cache:
        return _cache[cls]
    try:
        fn = _Builder().build(cls)
    except _Unsupported:
        _cache[cls] = None
        return None
    join, head = b''.join, _ENCAPSULATION

    def encode(msg):
        p = [head]
        fn(msg, p, 0)
        return join(p)
    encode.__qualname__ = f'encode_{cls.__name__}'
    _cache[cls] = encode
    return encode


def fast_publish(publisher):
    """The ``publish(msg)`` to call for ``publisher``: its message serialized by ``encoder``
    and published as bytes, or the typed ``publisher.publish`` when there is no encoder."""
    enc = encoder(publisher.msg_type)
    if enc is None:
        return publisher.publish

    def publish(msg):   # publisher.publish looked up at each call (a wrapper set later counts)
        publisher.publish(enc(msg))
    return publish
