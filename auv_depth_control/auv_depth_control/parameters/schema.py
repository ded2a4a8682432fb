"""The parameter schema type: each node parameter declared once (name, type, default, bounds or
choices, description, read-only), and the pure checks and YAML loading built on it.

Pure Python (no ROS). ``parameters.ros`` turns a ``ParamSpec`` list into ROS parameters with
descriptors; ``generate`` writes the YAML files and the README reference from the same lists.
"""

from dataclasses import dataclass
import math

from auv_depth_control.exceptions import ConfigError

__all__ = ['INF', 'ParamSpec', 'check_value', 'defaults', 'load_yaml_params']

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
        v = float(value) if kind == 'float' else int(value)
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


