"""Message definitions and type hashes for the bags, read from the ament index: no per-type code.

``message_definition('pkg/msg/Type')`` builds the ros2msg text that rosbag2 stores (the type's
installed ``.msg`` file, then every nested type after an ``=====``/``MSG: pkg/Type`` separator, as
rosbag2's LocalMessageDefinitionSource does), so ``ros2 bag`` and MCAP readers decode custom types
without having them installed. ``typestore_from_connections`` builds a rosbags typestore from those
stored texts only (Stores.EMPTY plus the bag's definitions).
"""

import importlib
from pathlib import Path
import re
import struct

from rosbags.typesys import (
    get_types_from_idl,
    get_types_from_msg,
    get_typestore,
    Stores,
)

from auv_depth_control.exceptions import BagError

__all__ = ['message_class', 'message_definition', 'type_hash', 'has_leading_stamp',
           'leading_stamp_ns', 'typestore_from_connections']

_SEP = '=' * 80 + '\n'
_PRIMITIVES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
    'uint32', 'int64', 'uint64', 'string', 'wstring', 'time', 'duration'))
_STAMP_TYPES = frozenset(('std_msgs/Header', 'std_msgs/msg/Header', 'builtin_interfaces/Time',
                          'builtin_interfaces/msg/Time'))


def _split_type(type_name):
    """'pkg/msg/Type' or 'pkg/Type' -> ('pkg', 'Type')."""
    parts = type_name.split('/')
    if len(parts) == 3 and parts[1] == 'msg':
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise BagError(f'not a message type name: {type_name!r}')


def message_class(type_name):
    """The Python message class of 'pkg/msg/Type' (what rclpy needs for its type support)."""
    pkg, name = _split_type(type_name)
    try:
        return getattr(importlib.import_module(f'{pkg}.msg'), name)
    except (ImportError, AttributeError) as e:
        raise BagError(f'message type {type_name} is not installed here: {e}') from None


def _msg_file(pkg, name):
    from ament_index_python.packages import (
        get_package_share_directory,
        PackageNotFoundError,
    )
    try:
        path = Path(get_package_share_directory(pkg)) / 'msg' / f'{name}.msg'
    except PackageNotFoundError:
        return None
    return path if path.is_file() else None


def _field_types(text, pkg):
    """Non-primitive field types of a .msg text, as 'pkg/Type' (sorted, like rosbag2)."""
    deps = set()
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        typ = re.sub(r'\[[^\]]*\]$', '', line.split()[0])
        typ = re.sub(r'<=\d+$', '', typ)
        if typ in _PRIMITIVES:
            continue
        if typ == 'Header':
            deps.add('std_msgs/Header')
        elif '/' in typ:
            deps.add('/'.join(_split_type(typ)))
        else:
            deps.add(f'{pkg}/{typ}')
    return sorted(deps)


def message_definition(type_name):
    """The ros2msg definition rosbag2 stores for ``type_name`` (nested types included).

    Read from the installed .msg files; falls back to rosbags' Jazzy typestore for a standard
    type whose .msg file is not installed. Raises BagError when neither knows the type.
    """
    pkg, name = _split_type(type_name)
    if _msg_file(pkg, name) is None:
        store = get_typestore(Stores.ROS2_JAZZY)
        full = f'{pkg}/msg/{name}'
        if full not in store.fielddefs:
            raise BagError(f'no message definition found for {type_name}')
        return store.generate_msgdef(full, ros_version=2)[0]
    seen = set()

    def text_of(p, n):
        path = _msg_file(p, n)
        if path is None:
            raise BagError(f'no .msg file for {p}/{n} (needed by {type_name})')
        text = path.read_text()
        out = text
        for dep in _field_types(text, p):
            if dep not in seen:
                seen.add(dep)
                out += '\n' + _SEP + f'MSG: {dep}\n' + text_of(*dep.split('/'))
        return out

    return text_of(pkg, name)


def _types_of(type_name, msgdef):
    if msgdef.startswith(_SEP + 'IDL: '):
        return get_types_from_idl(msgdef)
    return get_types_from_msg(msgdef, type_name)


def type_hash(type_name, msgdef):
    """RIHS01 type hash computed from a stored definition (rosbags' implementation)."""
    pkg, name = _split_type(type_name)
    store = get_typestore(Stores.EMPTY)
    store.register(_types_of(f'{pkg}/msg/{name}', msgdef))
    return store.hash_rihs01(f'{pkg}/msg/{name}')


def has_leading_stamp(msgdef):
    """True when the message's first field is a std_msgs/Header or a builtin_interfaces/Time,
    i.e. its CDR payload starts with the stamp (sec int32, nanosec uint32)."""
    for line in msgdef.split(_SEP, 1)[0].splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        if re.match(r'\S+\s+\w+\s*=', line):
            continue   # constant
        typ = line.split()[0]
        return typ in _STAMP_TYPES or typ == 'Header'
    return False


def leading_stamp_ns(data):
    """The stamp at the start of a CDR payload (see has_leading_stamp), in ns."""
    if len(data) < 12:
        raise BagError('CDR payload too short for a stamp')
    order = '<' if data[1] & 1 else '>'
    sec, nanosec = struct.unpack_from(order + 'iI', data, 4)
    return sec * 1_000_000_000 + nanosec


def typestore_from_connections(connections):
    """A rosbags typestore that knows only the types defined in these connections' stored
    message definitions (no installed interface packages needed)."""
    store = get_typestore(Stores.EMPTY)
    for c in connections:
        if not c.msgdef.data:
            raise BagError(f'the bag stores no message definition for {c.msgtype} ({c.topic})')
        store.register(_types_of(c.msgtype, c.msgdef.data))
    return store
