"""ROS side of the parameter schemas: declare from ``ParamSpec`` lists, validate changes whole.

Shared by the nodes of both Python packages (the plant simulator stands on this package). A
change is validated as a whole in the on-set callback and applied in the post-set callback.
"""

import sys

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterException,
)
from rclpy.parameter import Parameter

from auv_depth_control.exceptions import ConfigError, StartupError
from auv_depth_control.parameters.schema import check_value

__all__ = ['check_params_files', 'declare', 'exit_on_bad_parameters', 'ParameterSet',
           'params_files', 'StartupError']

_TYPES = {'bool': Parameter.Type.BOOL, 'int': Parameter.Type.INTEGER,
          'float': Parameter.Type.DOUBLE, 'str': Parameter.Type.STRING,
          'float_list': Parameter.Type.DOUBLE_ARRAY, 'str_list': Parameter.Type.STRING_ARRAY}


def _descriptor(spec):
    d = ParameterDescriptor(description=spec.description, read_only=spec.read_only,
                            type=_TYPES[spec.kind].value)
    if spec.choices:
        d.additional_constraints = 'one of: ' + ', '.join(spec.choices)
    if spec.kind == 'float' and (spec.low is not None or spec.high is not None):
        d.floating_point_range = [FloatingPointRange(
            from_value=float(spec.low if spec.low is not None else -1e308),
            to_value=float(spec.high if spec.high is not None else 1e308), step=0.0)]
    if spec.kind == 'int' and (spec.low is not None or spec.high is not None):
        d.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high),
                                        step=1)]
    return d


def declare(node, specs):
    """Declare every spec on ``node``; returns {name: value}. Raises StartupError."""
    values = {}
    for spec in specs:
        default = list(spec.default) if isinstance(spec.default, (list, tuple)) else spec.default
        try:
            p = node.declare_parameter(spec.name, default, _descriptor(spec))
        except (InvalidParameterTypeException, InvalidParameterValueException,
                ParameterException, TypeError, ValueError) as e:
            raise StartupError(f'{spec.name}: {_one_line(e)}') from None
        try:
            values[spec.name] = check_value(spec, p.value)
        except ConfigError as e:
            raise StartupError(str(e)) from None
    return values


def _one_line(e):
    return ' '.join(str(e).split())


class ParameterSet:
    """Current values plus whole-set validation of runtime changes: validate, then apply.

    ``build(values)`` turns a complete value dict into the node's configuration (raising
    ConfigError); ``apply(built)`` puts it in force. The on-set callback merges a change into
    the current values and builds the merged set, refusing the whole change with its reason
    when anything is wrong (the old values stay in force); the post-set callback, which rclpy
    runs only once every on-set callback has accepted and the values are stored, applies it.
    So a later refusal never leaves the node different from its parameters, and an accepted
    change is in force when the service call returns.
    """

    def __init__(self, node, specs, build, apply):
        self.node, self.build, self.apply = node, build, apply
        self.specs = {s.name: s for s in specs}
        self.values = declare(node, specs)
        try:
            self.built = build(dict(self.values))
        except ConfigError as e:
            raise StartupError(str(e)) from None
        self._candidate = None
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._post_set)

    def _on_set(self, params):
        self._candidate = None
        merged = dict(self.values)
        ours = False
        for p in params:
            spec = self.specs.get(p.name)
            if spec is None:
                continue   # not ours (use_sim_time and friends): rclpy handles them
            ours = True
            if spec.read_only:
                return SetParametersResult(successful=False,
                                           reason=f'{p.name}: read-only, set it at start')
            try:
                merged[p.name] = check_value(spec, p.value)
            except (ConfigError, TypeError, ValueError) as e:
                return SetParametersResult(successful=False, reason=_one_line(e))
        if not ours:
            return SetParametersResult(successful=True)
        try:
            built = self.build(dict(merged))
        except ConfigError as e:
            return SetParametersResult(successful=False, reason=_one_line(e))
        except (TypeError, ValueError, KeyError, IndexError) as e:
            return SetParametersResult(successful=False, reason=f'invalid change: {e}')
        self._candidate = (merged, built)
        return SetParametersResult(successful=True)

    def _post_set(self, params):
        if self._candidate is None or not any(p.name in self.specs for p in params):
            return
        (self.values, self.built), self._candidate = self._candidate, None
        self.apply(self.built)


def exit_on_bad_parameters(node_name, error, ros_args=None):
    """The one-line reason a node cannot start, on stderr and in the ROS log; exit status 2.

    With ``ros_args`` (rclpy is not initialised: the parameter files were refused) rclpy is
    initialised without the parameter files for the log, so the line goes through the ROS
    logger (console and log file); otherwise it is printed."""
    line = f'bad parameter: {error}'
    if ros_args is not None:
        import rclpy
        try:
            rclpy.init(args=_without_params_files(ros_args))
            rclpy.logging.get_logger(node_name).error(line)
            rclpy.try_shutdown()
        except Exception:   # noqa: BLE001 - the log is best effort; the line must come out
            print(f'[{node_name}] {line}', file=sys.stderr)
        sys.exit(2)
    print(f'[{node_name}] {line}', file=sys.stderr)
    sys.exit(2)


def params_files(args):
    """The ``--params-file`` paths of a ROS argument list."""
    out, in_ros = [], False
    args = list(args or [])
    for i, a in enumerate(args):
        if a == '--ros-args':
            in_ros = True
        elif a == '--':
            in_ros = False
        elif in_ros and a == '--params-file' and i + 1 < len(args):
            out.append(args[i + 1])
    return out


def _without_params_files(args):
    out, skip = [], False
    for a in args:
        if skip:
            skip = False
        elif a == '--params-file':
            skip = True
        else:
            out.append(a)
    return out


def check_params_files(node_name, specs, build, args):
    """Before rclpy reads them: every ``--params-file`` of ``args`` checked against the
    node's schema (``check_params_file``) and the merged values built whole. Raises
    ConfigError naming the file, the parameter and the reason."""
    from auv_depth_control.parameters.schema import check_params_file, defaults
    values = defaults(specs)
    files = params_files(args)
    for path in files:
        values.update(check_params_file(path, node_name, specs))
    if files and build is not None:
        try:
            build(dict(values))
        except ConfigError as e:
            raise ConfigError(f'{", ".join(files)}: {e}') from None
