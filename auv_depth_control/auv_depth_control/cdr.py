"""Decode the CDR bytes a raw subscription hands over into the message, without rclpy's
per-message conversion.

A typed rclpy subscription deserializes each sample into a C struct and then converts it to
Python through the message class's constructor (each nested message's ``__init__``, an
import statement inside every ``__init__``, ``kwargs.get`` and a property setter per field):
about 50 us of CPU for a DepthPlaneState on this machine, against about 2 us for the
``struct.unpack_from`` calls that read the same fields from the bytes. ``decoder(cls)``
builds that reader once per message type from the class's own field list (``SLOT_TYPES``)
and returns an instance of ``cls`` equal to what ``rclpy.serialization.deserialize_message``
gives: the same class, nested message classes, field values bit for bit (``array.array`` for
numeric sequences, ``str`` for strings, lists for sequences of strings, booleans and
messages), and the same ``_check_fields`` setting.

The wire format is plain CDR (XCDR1, the encoding ROS 2's rmw implementations use): a 4-byte
encapsulation header (0x00 0x01: little endian), then the fields in order, each primitive
aligned to its size (at most 8) from the end of the header, a string as a uint32 length
(with its terminating NUL) and the bytes, a sequence as a uint32 count and the elements. Any
other encapsulation (big endian, XCDR2, parameter lists) is handed to
``deserialize_message``, so is a message type with a field kind this module does not read
(fixed-size arrays, wide strings, char, byte): ``decoder`` returns None for those and the
caller subscribes typed. ``AUV_FAST_CDR=0`` in the environment turns the fast path off.
"""

import array
import importlib
import os
import struct
import sys

__all__ = ['decoder', 'fast_callback', 'field_layout']

# CDR primitive: rosidl type name -> (struct format character, size)
_PRIM = {'double': ('d', 8), 'float': ('f', 4), 'boolean': ('?', 1), 'int8': ('b', 1),
         'uint8': ('B', 1), 'int16': ('h', 2), 'uint16': ('H', 2), 'int32': ('i', 4),
         'uint32': ('I', 4), 'int64': ('q', 8), 'uint64': ('Q', 8)}
# numeric sequences are array.array of this type code in rosidl's Python messages
_ARRAY = {'double': 'd', 'float': 'f', 'int8': 'b', 'uint8': 'B', 'int16': 'h',
          'uint16': 'H', 'int32': 'i', 'uint32': 'I', 'int64': 'q', 'uint64': 'Q'}
_HEADER = 4   # encapsulation header bytes
_cache = {}


class _Unsupported(Exception):
    pass


def _nested_class(t):
    return getattr(importlib.import_module('.'.join(t.namespaces)), t.name)


def field_layout(cls):
    """The fields of the message class ``cls`` in wire order, as the encoder and the decoder
    walk them: a list ``[(field, struct format, size), ...]`` for each run of consecutive
    primitives of one size (one ``struct`` call, aligned once), a ``(field, rosidl type)``
    pair for every other field."""
    from rosidl_parser import definition as d
    run = []
    for field, t in zip(cls.get_fields_and_field_types(), cls.SLOT_TYPES):
        if isinstance(t, d.BasicType) and t.typename in _PRIM:
            fmt, size = _PRIM[t.typename]
            if run and run[0][2] != size:
                yield run
                run = []
            run.append((field, fmt, size))
            continue
        if run:
            yield run
            run = []
        yield field, t
    if run:
        yield run


class _Builder:
    """Python source of one decoding function per message type (little-endian CDR)."""

    def __init__(self):
        self.ns = {'_new': object.__new__, '_array': array.array,
                   '_swap': sys.byteorder != 'little'}   # array.frombytes: native order
        self.funcs = {}   # class -> function name
        self.src = []
        self._structs = {}

    def unpack(self, fmt):
        key = '<' + fmt
        if key not in self._structs:
            name = f'_u{len(self._structs)}'
            self.ns[name] = struct.Struct(key).unpack_from
            self._structs[key] = name
        return self._structs[key]

    def function(self, cls):
        if cls in self.funcs:
            return self.funcs[cls]
        from rosidl_parser import definition as d
        name = f'_dec{len(self.funcs)}'
        self.funcs[cls] = name
        cname = f'_C{len(self.funcs)}'
        self.ns[cname] = cls
        module = sys.modules[cls.__module__]
        self.ns[cname + '_cf'] = getattr(module, 'ros_python_check_fields', '') == '1'
        body = [f'm = _new({cname})', f'm._check_fields = {cname}_cf']
        for item in field_layout(cls):
            if isinstance(item, list):   # consecutive primitives of one size: one unpack
                size = item[0][2]
                if size > 1:
                    body.append(f'o = (o + {size - 1}) & -{size}')
                fmt = ''.join(g[1] for g in item)
                targets = ', '.join(f'm._{g[0]}' for g in item) + (',' if len(item) == 1 else '')
                body.append(f'{targets} = {self.unpack(fmt)}(b, o + {_HEADER})')
                body.append(f'o += {size * len(item)}')
                continue
            field, t = item
            if isinstance(t, d.AbstractString) and not isinstance(t, d.AbstractWString):
                body += self._string(f'm._{field}')
            elif isinstance(t, d.NamespacedType):
                body.append(f'm._{field}, o = {self.function(_nested_class(t))}(b, o)')
            elif isinstance(t, d.AbstractSequence):
                body += self._sequence(f'm._{field}', t.value_type, d)
            else:
                raise _Unsupported(f'{cls.__name__}.{field}: {t}')
        body.append('return m, o')
        self.src.append(f'def {name}(b, o):\n' + ''.join(f'    {x}\n' for x in body))
        return name

    def _count(self):
        return ['o = (o + 3) & -4', f'n, = {self.unpack("I")}(b, o + {_HEADER})', 'o += 4']

    def _string(self, target):
        # length with the terminating NUL (0 from some writers for an empty string)
        return self._count() + [
            f"{target} = str(b[o + {_HEADER}:o + {_HEADER - 1} + n], 'utf-8') if n else ''",
            'o += n']

    def _sequence(self, target, vt, d):
        lines = self._count()
        if isinstance(vt, d.BasicType) and vt.typename in _ARRAY:
            size = _PRIM[vt.typename][1]
            lines += [f"a = _array('{_ARRAY[vt.typename]}')", 'if n:']
            if size > 1:
                lines.append(f'    o = (o + {size - 1}) & -{size}')
            lines += [f'    a.frombytes(b[o + {_HEADER}:o + {_HEADER} + n * {size}])',
                      '    if _swap:', '        a.byteswap()',
                      f'    o += n * {size}', f'{target} = a']
        elif isinstance(vt, d.BasicType) and vt.typename == 'boolean':
            lines += [f'{target} = [x != 0 for x in b[o + {_HEADER}:o + {_HEADER} + n]]',
                      'o += n']
        elif isinstance(vt, d.AbstractString) and not isinstance(vt, d.AbstractWString):
            lines += ['s = []', 'for _ in range(n):',   # k: the element's own length
                      '    o = (o + 3) & -4',
                      f'    k, = {self.unpack("I")}(b, o + {_HEADER})', '    o += 4',
                      f"    s.append(str(b[o + {_HEADER}:o + {_HEADER - 1} + k], 'utf-8') "
                      "if k else '')", '    o += k', f'{target} = s']
        elif isinstance(vt, d.NamespacedType):
            fn = self.function(_nested_class(vt))
            lines += ['s = []', 'for _ in range(n):', f'    v, o = {fn}(b, o)',
                      '    s.append(v)', f'{target} = s']
        else:
            raise _Unsupported(f'sequence of {vt}')
        return lines

    def build(self, cls):
        top = self.function(cls)
        exec(compile('\n'.join(reversed(self.src)), f'<cdr {cls.__name__}>', 'exec'), self.ns)
        fn = self.ns[top]
        return lambda b: fn(b, 0)[0]


def decoder(cls):
    """``decode(data) -> cls instance`` for the serialized CDR ``data`` of a ``cls`` message
    (what a raw subscription passes), or None when this module does not read every field of
    ``cls`` (or ``AUV_FAST_CDR=0``): subscribe typed then."""
    if os.environ.get('AUV_FAST_CDR', '1') == '0':
        return None
    if cls in _cache:
        return _cache[cls]
    try:
        le = _Builder().build(cls)
    except _Unsupported:
        _cache[cls] = None
        return None
    from rclpy.serialization import deserialize_message

    def decode(data):
        """The message, or None for bytes that are not one (truncated, garbage): such a
        sample is dropped, it never reaches the callback and never raises in the executor."""
        try:
            if data[:2] == b'\x00\x01':
                return le(data)
        except (struct.error, IndexError, ValueError, UnicodeDecodeError, TypeError):
            pass   # not what the type says: let rclpy's own path judge it
        try:
            return deserialize_message(data, cls)   # another encapsulation: rclpy's own path
        except Exception:   # noqa: BLE001 - rclpy raises several kinds for bad bytes
            return None
    decode.__qualname__ = f'decode_{cls.__name__}'
    _cache[cls] = decode
    return decode


def fast_callback(cls, fn):
    """``(callback, raw)`` for a subscription of ``cls`` whose callback is ``fn(msg)``:
    ``(bytes -> fn(decoded), True)`` when ``decoder(cls)`` reads the type, else ``(fn,
    False)`` (a typed subscription). Pass ``raw=raw`` to ``create_subscription``."""
    dec = decoder(cls)
    if dec is None:
        return fn, False

    def callback(data):
        msg = dec(data)
        if msg is not None:
            fn(msg)
    return callback, True
