"""The parameter schema type: each node parameter declared once (name, type, default, bounds or
choices, description, read-only), and the pure checks and YAML loading built on it.

Pure Python (no ROS). ``parameters.ros`` turns a ``ParamSpec`` list into ROS parameters with
descriptors; ``generate`` writes the YAML files and the README reference from the same lists.
"""

from dataclasses import dataclass
import math

from auv_depth_control.exceptions import ConfigError

__all__ = ['INF', 'ParamSpec', 'check_file_value', 'check_params_file', 'check_value',
           'defaults', 'load_yaml_params']

# Parameters every rclpy node has besides its schema (all booleans).
ROS_OWN = ('use_sim_time', 'start_type_description_service')

INF = 1e9  # "no bound" for descriptor ranges


@dataclass(frozen=True)
class ParamSpec:
    name: str
    default: object
    description: str
    low: float | None = None      # inclusive bounds for numbers (and each element of a list)
    high: float | None = None
    choices: tuple[str, ...] | None = None   # allowed strings
    read_only: bool = False
    max_len: int = 64    # lists: at most this many entries (checked before any entry)

    @property
    def kind(self):
        d = self.default
        if isinstance(d, bool):
            return 'bool'
        if isinstance(d, int):
            return 'int'
        if isinstance(d, float):
            return 'float'
        if isinstance(d, str):
            return 'str'
        if isinstance(d, (list, tuple)):
            return 'str_list' if d and isinstance(d[0], str) else 'float_list'
        raise TypeError(f'{self.name}: unsupported default {d!r}')


def check_value(spec, value):
    """Check one value against its spec; returns it normalized or raises ConfigError."""
    kind, name = spec.kind, spec.name
    if kind in ('float_list', 'str_list'):
        if isinstance(value, (str, bytes)) or not hasattr(value, '__len__'):
            raise ConfigError(f'{name}: expected a list, got {type(value).__name__}')
        if len(value) > spec.max_len:
            raise ConfigError(f'{name}: {len(value)} entries, at most {spec.max_len}')
    if kind == 'float_list':
        vals = [float(v) for v in value]
        for v in vals:
            if not math.isfinite(v):
                raise ConfigError(f'{name}: entries must be finite, got {vals}')
            _bounds(spec, v)
        return vals
    if kind == 'str_list':
        vals = [str(v) for v in value]
        if spec.choices is not None:
            for v in vals:
                if v not in spec.choices:
                    raise ConfigError(f'{name}: {v!r} is not one of {list(spec.choices)}')
        return vals
    if kind in ('float', 'int'):
        if isinstance(value, float) and not math.isfinite(value):   # int() would overflow
            raise ConfigError(f'{name}: must be finite, got {value}')
        try:
            v = float(value) if kind == 'float' else int(value)
        except (TypeError, ValueError) as e:
            raise ConfigError(f'{name}: expected a number, got {value!r}') from e
        if not math.isfinite(v):
            raise ConfigError(f'{name}: must be finite, got {v}')
        _bounds(spec, v)
        return v
    if kind == 'str' and spec.choices is not None and value not in spec.choices:
        raise ConfigError(f'{name}: {value!r} is not one of {list(spec.choices)}')
    return value


def _bounds(spec, v):
    if spec.low is not None and v < spec.low:
        raise ConfigError(f'{spec.name}: {v} is below the minimum {spec.low}')
    if spec.high is not None and v > spec.high:
        raise ConfigError(f'{spec.name}: {v} is above the maximum {spec.high}')


def load_yaml_params(paths, node, specs):
    """Schema defaults overlaid with the ``node`` (and ``/**``) blocks of ROS parameter
    files, in order; unknown names are ignored, as rclpy does for undeclared parameters."""
    import yaml
    values = defaults(specs)
    names = {s.name for s in specs}
    for path in paths:
        with open(path) as f:
            doc = yaml.safe_load(f) or {}
        for key in ('/**', node, '/' + node, '/**/' + node):
            block = (doc.get(key) or {}).get('ros__parameters') or {}
            values.update({k: v for k, v in block.items() if k in names})
    return values


def defaults(specs):
    return {s.name: (list(s.default) if isinstance(s.default, (list, tuple)) else s.default)
            for s in specs}




# The Python types of each ROS parameter type, as rclpy takes them from a file or -p: strict
# (an integer is not a double: rclpy refuses '1' for a DOUBLE parameter).
_KIND_TYPES = {'bool': (bool,), 'int': (int,), 'float': (float,), 'str': (str,)}


def check_file_value(spec, value):
    """``check_value`` with the types a parameter file (or a -p override) must use, as rclpy
    checks them: no string for a number, no integer for a double, no number for a string, no
    empty list (rcl cannot type one and silently drops it)."""
    kind = spec.kind
    if kind in ('float_list', 'str_list'):
        if not isinstance(value, list):
            raise ConfigError(f'{spec.name}: expected a list, got {type(value).__name__} '
                              f'{value!r}')
        if not value:
            raise ConfigError(f'{spec.name}: empty list (rcl drops it, the default would '
                              'stay in force)')
        want = (str,) if kind == 'str_list' else (float,)
        bad = next((v for v in value if isinstance(v, bool) or not isinstance(v, want)), None)
        if bad is not None:
            raise ConfigError(f'{spec.name}: entry {bad!r} is not a '
                              f'{"string" if kind == "str_list" else "double"}')
    elif isinstance(value, bool) != (kind == 'bool') or not isinstance(value, _KIND_TYPES[kind]):
        raise ConfigError(f'{spec.name}: expected {kind}, got {type(value).__name__} '
                          f'{value!r}')
    return check_value(spec, value)


def _flatten(block, prefix=''):
    for k, v in block.items():
        if isinstance(v, dict):
            yield from _flatten(v, f'{prefix}{k}.')
        else:
            yield f'{prefix}{k}', v


def _applies(key, node):
    key = str(key)
    return key in ('/**', node) or key.endswith('/' + node)


def _refuse_anchors(path, text):
    """rcl's parameter-file parser has no YAML anchors or aliases (``&a`` / ``*a``): refuse
    them with the line, instead of a traceback from rclpy at start."""
    import yaml
    for ev in yaml.parse(text, Loader=yaml.SafeLoader):
        if isinstance(ev, yaml.AliasEvent) or getattr(ev, 'anchor', None) is not None:
            raise ConfigError(f'{path}: line {ev.start_mark.line + 1}: YAML anchors and '
                              'aliases (&name, *name) are not supported in ROS parameter '
                              'files: write the values out')


# file text -> document: compose checks the same files for each of its nodes
_LOADED: dict[str, object] = {}


def _load_checked(path, text):
    """``_refuse_anchors`` + ``yaml.safe_load``, with libyaml's C parser when it is there
    (several times faster: the start-up of every node parses its files) and once per text
    in a process; a text the C parser refuses or that has anchors goes the Python way, whose
    errors and marks the messages report. (hperf: start-up cost.)"""
    import copy

    import yaml
    if text in _LOADED:
        return copy.deepcopy(_LOADED[text])   # the caller may keep (and change) its values
    fast = getattr(yaml, 'CSafeLoader', None)
    doc = None
    if fast is not None:
        try:
            if not any(isinstance(ev, yaml.AliasEvent) or getattr(ev, 'anchor', None)
                       is not None for ev in yaml.parse(text, Loader=fast)):
                doc = (yaml.load(text, Loader=fast),)
        except yaml.YAMLError:
            doc = None
    if doc is None:
        _refuse_anchors(path, text)
        doc = (yaml.safe_load(text),)
    if len(_LOADED) < 64:
        _LOADED[text] = copy.deepcopy(doc[0])
    return doc[0]


def check_params_file(path, node, specs):
    """Check the blocks of the ROS parameter file ``path`` that apply to ``node`` against
    ``specs``: raises ConfigError('<path>: <parameter>: <reason>') for an unreadable or
    unparsable file, an unknown parameter of this node (in a block for it by name), a wrong
    type, an empty list or a value out of bounds. Returns {name: value} of what it sets."""
    import yaml
    try:
        with open(path, 'rb') as f:
            raw = f.read()
    except OSError as e:
        raise ConfigError(f'{path}: cannot read the file: {e.strerror}') from None
    try:
        text = raw.decode('utf-8')
        if '\x00' in text:
            raise UnicodeDecodeError('utf-8', raw, text.index('\x00'), 0, 'NUL byte')
    except UnicodeDecodeError:
        raise ConfigError(f'{path}: not a text (UTF-8) file: a ROS parameter file is YAML') \
            from None
    try:
        doc = _load_checked(path, text)
    except yaml.YAMLError as e:
        mark = getattr(e, 'problem_mark', None)
        where = f' (line {mark.line + 1})' if mark is not None else ''
        problem = getattr(e, 'problem', None) or str(e).splitlines()[0]
        raise ConfigError(f'{path}: not a valid YAML file{where}: {problem}') from None
    if doc is None:
        return {}
    if not isinstance(doc, dict):
        raise ConfigError(f'{path}: expected node names at the top level')
    by_name = {s.name: s for s in specs}
    values = {}
    for key, block in doc.items():
        if not _applies(key, node):
            continue
        params = (block or {}).get('ros__parameters') if isinstance(block, dict) else None
        if not isinstance(params, dict):
            raise ConfigError(f'{path}: {key}: expected a ros__parameters mapping')
        for name, value in _flatten(params):
            spec = by_name.get(name)
            if spec is None:
                if name in ROS_OWN:
                    if not isinstance(value, bool):
                        raise ConfigError(f'{path}: {name}: expected bool, got '
                                          f'{type(value).__name__} {value!r}')
                    continue
                if name.startswith('qos_overrides.'):
                    continue
                if str(key) == '/**':
                    continue   # a block for every node: the other nodes' parameters
                raise ConfigError(f'{path}: {name}: unknown parameter of {node}')
            try:
                values[name] = check_file_value(spec, value)
            except ConfigError as e:
                raise ConfigError(f'{path}: {e}') from None
    return values
