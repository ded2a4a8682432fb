"""parameters.schema: the ParamSpec type and the pure checks built on it (no ROS).

Families, each proving one rule:
- kinds: a spec's kind comes from its default's type (bool before int; a list of strings).
- check_value: bounds inclusive and named; non-finite numbers refused; choices for strings and
  for each entry of a string list; "expected a list" and the length limit for lists.
- check_file_value: the types rclpy takes from a file (no string for a number, no integer for
  a double, no bool for an int, no empty list, list entries typed).
- check_params_file: blocks that apply to the node; unknown names refused only in a block for
  it by name; use_sim_time must be a bool; unreadable, binary, unparsable files and YAML
  anchors give one message naming the file.
- load_yaml_params / defaults: overlay in order, unknown names ignored, lists copied.
"""

import math

import pytest

from auv_depth_control.exceptions import ConfigError
from auv_depth_control.parameters.schema import (
    check_file_value,
    check_params_file,
    check_value,
    defaults,
    INF,
    load_yaml_params,
    ParamSpec,
)

F = ParamSpec('gain', 1.5, 'a gain', 0.25, 4.0)
N = ParamSpec('count', 3, 'a count', 1, 9)
B = ParamSpec('flag', True, 'a flag')
S = ParamSpec('mode', 'pid', 'a mode', choices=('pid', 'fuzzy'))
T = ParamSpec('text', 'x', 'free text')
FL = ParamSpec('points', [0.0, 1.0], 'points', -2.0, 2.0, max_len=3)
SL = ParamSpec('types', ['tri'], 'types', choices=('tri', 'trap'), max_len=2)
SLF = ParamSpec('labels', ['a'], 'labels')


def test_kinds():
    assert [s.kind for s in (F, N, B, S, FL, SL)] == ['float', 'int', 'bool', 'str',
                                                      'float_list', 'str_list']
    assert ParamSpec('e', (), 'empty tuple').kind == 'float_list'
    with pytest.raises(TypeError, match='x: unsupported default None'):
        ParamSpec('x', None, 'none').kind
    assert INF == 1e9


@pytest.mark.parametrize('v', [0.25, 4.0, 1.0])
def test_bounds_are_inclusive(v):
    assert check_value(F, v) == v


def test_below_and_above_name_the_parameter_and_the_bound():
    with pytest.raises(ConfigError, match=r'^gain: 0.2 is below the minimum 0.25$'):
        check_value(F, 0.2)
    with pytest.raises(ConfigError, match=r'^gain: 4.5 is above the maximum 4.0$'):
        check_value(F, 4.5)
    with pytest.raises(ConfigError, match=r'^count: 0 is below the minimum 1$'):
        check_value(N, 0)
    assert check_value(N, 9) == 9 and isinstance(check_value(N, 9.0), int)
    assert isinstance(check_value(F, 2), float)


@pytest.mark.parametrize('v', [math.nan, math.inf, -math.inf])
def test_non_finite_numbers_are_refused(v):
    with pytest.raises(ConfigError, match=r'^gain: must be finite, got'):
        check_value(F, v)
    with pytest.raises(ConfigError, match=r'^points: entries must be finite'):
        check_value(FL, [0.0, v])
    with pytest.raises(ConfigError, match=r'must be finite, got'):   # int(): no OverflowError
        check_value(N, v)


def test_unbounded_spec_takes_any_finite_number():
    free = ParamSpec('free', 0.0, 'free')
    assert check_value(free, -1e300) == -1e300


def test_choices_of_a_string():
    assert check_value(S, 'fuzzy') == 'fuzzy'
    with pytest.raises(ConfigError, match=r"^mode: 'lqr' is not one of \['pid', 'fuzzy'\]$"):
        check_value(S, 'lqr')
    assert check_value(T, 'anything') == 'anything'


def test_choices_of_each_entry_of_a_string_list():
    assert check_value(SL, ['tri', 'trap']) == ['tri', 'trap']
    with pytest.raises(ConfigError, match=r"^types: 'gauss' is not one of \['tri', 'trap'\]$"):
        check_value(SL, ['tri', 'gauss'])
    assert check_value(SLF, ['z', 3]) == ['z', '3']


@pytest.mark.parametrize('spec', [FL, SL])
@pytest.mark.parametrize('v', ['tri', b'tri', 3.0, None])
def test_a_list_spec_expects_a_list(spec, v):
    with pytest.raises(ConfigError, match=rf'^{spec.name}: expected a list, got '
                       rf'{type(v).__name__}$'):
        check_value(spec, v)


def test_list_length_limit_is_checked_before_any_entry():
    assert check_value(FL, [0.0, 1.0, 2.0]) == [0.0, 1.0, 2.0]
    with pytest.raises(ConfigError, match=r'^points: 4 entries, at most 3$'):
        check_value(FL, [0.0, 1.0, 2.0, math.nan])
    with pytest.raises(ConfigError, match=r'^types: 3 entries, at most 2$'):
        check_value(SL, ['gauss'] * 3)
    with pytest.raises(ConfigError, match=r'^points: 2.5 is above the maximum 2.0$'):
        check_value(FL, [0.0, 2.5])
    assert check_value(FL, (1, 2)) == [1.0, 2.0]


@pytest.mark.parametrize('spec,v,why', [
    (F, '1.5', 'expected float, got str'), (F, 2, 'expected float, got int'),
    (F, True, 'expected float, got bool'), (N, 2.0, 'expected int, got float'),
    (N, False, 'expected int, got bool'), (B, 1, 'expected bool, got int'),
    (B, 'true', 'expected bool, got str'), (S, 3, 'expected str, got int'),
])
def test_file_values_have_the_types_rclpy_takes(spec, v, why):
    with pytest.raises(ConfigError, match=rf'^{spec.name}: {why}'):
        check_file_value(spec, v)


def test_file_values_of_the_right_type_pass_through_check_value():
    assert check_file_value(F, 2.5) == 2.5
    assert check_file_value(N, 4) == 4
    assert check_file_value(B, False) is False
    with pytest.raises(ConfigError, match='above the maximum'):
        check_file_value(F, 5.0)


def test_file_lists():
    assert check_file_value(FL, [0.5, 1.5]) == [0.5, 1.5]
    assert check_file_value(SL, ['trap']) == ['trap']
    with pytest.raises(ConfigError, match=r'^points: expected a list, got tuple \(1.0,\)$'):
        check_file_value(FL, (1.0,))
    with pytest.raises(ConfigError, match=r'^points: empty list \(rcl drops it'):
        check_file_value(FL, [])
    with pytest.raises(ConfigError, match=r'^points: entry 1 is not a double$'):
        check_file_value(FL, [0.5, 1])
    with pytest.raises(ConfigError, match=r'^points: entry True is not a double$'):
        check_file_value(FL, [True])
    with pytest.raises(ConfigError, match=r'^types: entry 2 is not a string$'):
        check_file_value(SL, ['tri', 2])


SPECS = (F, N, S, FL)


def _file(tmp_path, text, name='p.yaml'):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def test_blocks_that_apply(tmp_path):
    path = _file(tmp_path, 'node_a:\n  ros__parameters:\n    gain: 2.0\n'
                 '/**:\n  ros__parameters:\n    count: 4\n    other_nodes_param: 1\n'
                 '/ns/node_a:\n  ros__parameters:\n    mode: fuzzy\n'
                 'node_b:\n  ros__parameters:\n    gain: 9.0\n    zzz: 1\n')
    assert check_params_file(path, 'node_a', SPECS) == {'gain': 2.0, 'count': 4,
                                                        'mode': 'fuzzy'}


def test_nested_names_are_flattened(tmp_path):
    spec = ParamSpec('a.b', 1.0, 'nested')
    path = _file(tmp_path, 'n:\n  ros__parameters:\n    a:\n      b: 2.0\n')
    assert check_params_file(path, 'n', (spec,)) == {'a.b': 2.0}


def test_unknown_name_in_a_block_for_the_node(tmp_path):
    path = _file(tmp_path, 'n:\n  ros__parameters:\n    gian: 2.0\n')
    with pytest.raises(ConfigError, match=rf'^{path}: gian: unknown parameter of n$'):
        check_params_file(path, 'n', SPECS)


def test_ros_own_parameters(tmp_path):
    ok = _file(tmp_path, 'n:\n  ros__parameters:\n    use_sim_time: true\n'
               '    start_type_description_service: false\n    qos_overrides./x.depth: 3\n')
    assert check_params_file(ok, 'n', SPECS) == {}
    bad = _file(tmp_path, 'n:\n  ros__parameters:\n    use_sim_time: "yes"\n', 'b.yaml')
    with pytest.raises(ConfigError, match=rf"^{bad}: use_sim_time: expected bool, got str "
                       r"'yes'$"):
        check_params_file(bad, 'n', SPECS)


def test_a_bad_value_names_the_file(tmp_path):
    path = _file(tmp_path, 'n:\n  ros__parameters:\n    gain: "2.0"\n')
    with pytest.raises(ConfigError, match=rf'^{path}: gain: expected float, got str'):
        check_params_file(path, 'n', SPECS)


def test_files_that_are_not_parameter_files(tmp_path):
    with pytest.raises(ConfigError, match=r'cannot read the file: No such file'):
        check_params_file(str(tmp_path / 'missing.yaml'), 'n', SPECS)
    binary = tmp_path / 'bin.yaml'
    binary.write_bytes(bytes(range(200, 256)))
    with pytest.raises(ConfigError, match=r'not a text \(UTF-8\) file'):
        check_params_file(str(binary), 'n', SPECS)
    nul = tmp_path / 'nul.yaml'
    nul.write_bytes(b'n:\x00\n')
    with pytest.raises(ConfigError, match=r'not a text \(UTF-8\) file'):
        check_params_file(str(nul), 'n', SPECS)
    bad = _file(tmp_path, 'n:\n  ros__parameters:\n    a: [b\n', 'bad.yaml')
    with pytest.raises(ConfigError, match=rf'^{bad}: not a valid YAML file \(line \d+\)'):
        check_params_file(bad, 'n', SPECS)
    anchors = _file(tmp_path, 'n:\n  ros__parameters:\n    gain: &g 2.0\n    count: *g\n',
                    'anc.yaml')
    with pytest.raises(ConfigError, match=rf'^{anchors}: line 3: YAML anchors and aliases'):
        check_params_file(anchors, 'n', SPECS)
    assert check_params_file(_file(tmp_path, '', 'empty.yaml'), 'n', SPECS) == {}
    with pytest.raises(ConfigError, match='expected node names at the top level'):
        check_params_file(_file(tmp_path, '- a\n', 'list.yaml'), 'n', SPECS)
    with pytest.raises(ConfigError, match=r'n: expected a ros__parameters mapping'):
        check_params_file(_file(tmp_path, 'n:\n  gain: 1.0\n', 'flat.yaml'), 'n', SPECS)


def test_load_yaml_params_overlays_in_order(tmp_path):
    a = _file(tmp_path, '/**:\n  ros__parameters:\n    gain: 2.0\n    count: 5\n', 'a.yaml')
    b = _file(tmp_path, 'n:\n  ros__parameters:\n    gain: 3.0\n    unknown: 1\n', 'b.yaml')
    c = _file(tmp_path, '', 'c.yaml')
    v = load_yaml_params([a, b, c], 'n', SPECS)
    assert v == {'gain': 3.0, 'count': 5, 'mode': 'pid', 'points': [0.0, 1.0]}


def test_defaults_copy_the_lists():
    d = defaults((FL, SL, F))
    assert d == {'points': [0.0, 1.0], 'types': ['tri'], 'gain': 1.5}
    d['points'].append(9.0)
    assert FL.default == [0.0, 1.0] and defaults((FL,))['points'] == [0.0, 1.0]
    t = ParamSpec('t', (1.0, 2.0), 'tuple default')
    assert defaults((t,))['t'] == [1.0, 2.0]


def test_the_default_list_limit_is_64_entries():
    spec = ParamSpec('xs', [0.0], 'a list')
    assert spec.max_len == 64
    assert len(check_value(spec, [0.0] * 64)) == 64
    with pytest.raises(ConfigError, match=r'^xs: 65 entries, at most 64$'):
        check_value(spec, [0.0] * 65)
    assert ParamSpec('x', 1.0, 'x').read_only is False
    assert (ParamSpec('x', 1.0, 'x').low, ParamSpec('x', 1.0, 'x').high) == (None, None)
