"""parameters.controller: the controller's schema and its mapping to the core objects.

Families: every parameter lands in the field it names (distinct values, read back); errors of
the core name the parameter as the schema spells it; the cross-parameter checks refuse with
their reason; the defaults and the paper's file build; read-only and choices as declared.
"""

import pytest

from auv_depth_control.exceptions import ConfigError
from auv_depth_control.parameters.controller import (
    controller_from_params,
    CONTROLLER_PARAMS,
    default_controller_config,
    MAX_GAIN,
    MIN_RATE_LIMIT,
    NODE_PARAMS,
    paper_controller_config,
)
from auv_depth_control.parameters.schema import check_value, defaults, INF

SPECS = {s.name: s for s in NODE_PARAMS}


def build(**over):
    p = defaults(NODE_PARAMS)
    for k, v in over.items():
        name = k.replace('__', '.')
        p[name] = check_value(SPECS[name], v)
    return controller_from_params(p)


def test_every_setting_lands_where_it_is_named():
    cfg, s = build(rate_hz=40.0, watchdog__timeout=0.7, failsafe__delta_s=0.05,
                   failsafe__max_depth=150.0, failsafe__surfacing_pitch=0.15,
                   state__min_depth=-3.0, state__max_depth=900.0, state__max_abs_pitch=1.2,
                   state__frozen_timeout=2.5, setpoint__min_depth=0.5,
                   setpoint__max_depth=80.0, state__max_age=0.35, state__max_future=0.45,
                   state__time_jump=1.25, setpoint__timeout=3.5)
    assert (s.rate_hz, s.watchdog_timeout, s.failsafe_delta_s, s.failsafe_max_depth,
            s.surfacing_pitch, s.state_min_depth, s.state_max_depth, s.state_max_abs_pitch,
            s.frozen_timeout, s.setpoint_min_depth, s.setpoint_max_depth, s.state_max_age,
            s.state_max_future, s.state_time_jump, s.setpoint_timeout) == (
        40.0, 0.7, 0.05, 150.0, 0.15, -3.0, 900.0, 1.2, 2.5, 0.5, 80.0, 0.35, 0.45, 1.25, 3.5)


def test_every_gain_lands_where_it_is_named():
    cfg, _ = build(mode='fuzzy_lead', fuzzy__e_gain=3.1, fuzzy__de_gain=5.2, fuzzy__u_gain=1.7,
                   fuzzy__de_filter=0.03, fuzzy__integral_gain=0.02,
                   fuzzy__integral_limit=0.07, lead__gain=0.9, lead__time_constant=1.7,
                   lead__alpha=0.45, pitch_limit=0.28, delta_limit=0.35,
                   delta_rate_limit=0.45, bumpless_time=1.5, feedforward__speed=2.4,
                   feedforward__lead_time=0.6, min_speed=0.6, integral_band=0.4,
                   outer_pid__kp=0.21, outer_pid__ki=0.011, outer_pid__kd=0.31,
                   inner_pid__kp=1.9, inner_pid__ki=1.8, inner_pid__kd=2.1,
                   inner_pid__derivative_filter=0.06, inner_pid__anti_windup='clamp',
                   inner_pid__tracking_time=0.8, speed_scheduling=False)
    assert (cfg.mode, cfg.e_gain, cfg.de_gain, cfg.u_gain, cfg.de_filter,
            cfg.fuzzy_integral_gain, cfg.fuzzy_integral_limit) == (
        'fuzzy_lead', 3.1, 5.2, 1.7, 0.03, 0.02, 0.07)
    assert (cfg.lead.gain, cfg.lead.time_constant, cfg.lead.alpha) == (0.9, 1.7, 0.45)
    assert (cfg.pitch_limit, cfg.delta_limit, cfg.delta_rate_limit, cfg.bumpless_time,
            cfg.feedforward_speed, cfg.feedforward_lead_time, cfg.min_speed,
            cfg.integral_band, cfg.speed_scheduling) == (
        0.28, 0.35, 0.45, 1.5, 2.4, 0.6, 0.6, 0.4, False)
    o, i = cfg.outer_pid, cfg.inner_pid
    assert (o.kp, o.ki, o.kd, o.name) == (0.21, 0.011, 0.31, 'outer_pid')
    assert (i.kp, i.ki, i.kd, i.derivative_filter, i.anti_windup, i.tracking_time,
            i.name) == (1.9, 1.8, 2.1, 0.06, 'clamp', 0.8, 'inner_pid')


def test_filters_land_where_they_are_named():
    cfg, _ = build(reference__bandwidth=0.6, reference__max_rate=0.5,
                   observer__depth_noise=0.03, observer__enabled=True)
    assert cfg.reference.bandwidth == 0.6 and cfg.reference.max_rate == 0.5
    assert cfg.observer.depth_noise == 0.03 and cfg.observer.enabled is True


@pytest.mark.parametrize('over,match', [
    ({'lead.max_hf_gain': 2.0, 'lead.gain': 1.0, 'lead.alpha': 0.4}, r'^lead\.alpha: '),
    ({'fuzzy.e.points': [0.5]}, r'^fuzzy\.e\.'),
    ({'fuzzy.rules': ['NB NB']}, r'^fuzzy\.'),
    ({'failsafe.delta_s': 0.3, 'delta_limit': 0.2},
     r'^failsafe\.delta_s: \|0\.3\| exceeds delta_limit 0\.2$'),
    # (the schema's ranges, min <= 0 < 0.1 <= max, already exclude these: the check is the
    # whole-set guard of a dict built in code)
    ({'state.min_depth': 0.5, 'state.max_depth': 0.3, 'failsafe.max_depth': 0.2},
     r'^state\.max_depth: must be > state\.min_depth$'),
    ({'state.min_depth': 0.3, 'state.max_depth': 0.3, 'failsafe.max_depth': 0.2},
     r'^state\.max_depth: must be > state\.min_depth$'),
    ({'setpoint.min_depth': 5.0, 'setpoint.max_depth': 5.0},
     r'^setpoint\.max_depth: must be > setpoint\.min_depth$'),
    ({'delta_rate_limit': MIN_RATE_LIMIT / 2}, r'^delta_rate_limit: .* freezes the command'),
    ({'fuzzy.default_output': -2.0}, r'^fuzzy\.default_output: -2\.0 is outside the u'),
    ({'failsafe.max_depth': 1000.5}, r'^failsafe\.max_depth: 1000\.5 m is beyond'),
])
def test_whole_set_checks_name_the_parameter(over, match):
    p = defaults(NODE_PARAMS)
    p.update(over)
    with pytest.raises(ConfigError, match=match):
        controller_from_params(p)


def test_the_boundaries_of_the_cross_checks_are_legal():
    p = defaults(NODE_PARAMS)
    p.update({'failsafe.delta_s': 0.4, 'delta_limit': 0.4, 'delta_rate_limit': MIN_RATE_LIMIT,
              'failsafe.max_depth': 1000.0, 'fuzzy.default_output': 0.1875})
    cfg, s = controller_from_params(p)
    assert s.failsafe_max_depth == s.state_max_depth == 1000.0
    assert cfg.default_output == 0.1875 and cfg.delta_rate_limit == MIN_RATE_LIMIT


def test_a_core_error_is_renamed_to_the_parameter():
    p = defaults(NODE_PARAMS)
    p['feedforward.lead_time'] = -1.0
    with pytest.raises(ConfigError, match=r'^feedforward\.lead_time:'):
        controller_from_params(p)
    p = defaults(NODE_PARAMS)
    p['fuzzy.de_filter'] = -0.5
    with pytest.raises(ConfigError, match=r'^fuzzy\.de_filter:'):
        controller_from_params(p)


def test_defaults_and_the_paper_build():
    cfg = default_controller_config()
    assert cfg.mode == 'pid' and cfg.delta_limit == 0.4
    assert default_controller_config(mode='fuzzy', lead__gain=0.5).mode == 'fuzzy'
    assert default_controller_config(lead__gain=0.5).lead.gain == 0.5
    paper = paper_controller_config()
    assert paper.mode == 'fuzzy_lead' and paper.u_gain == 3.0
    assert paper_controller_config(fuzzy__u_gain=2.0).u_gain == 2.0


def test_declared_as_documented():
    assert MAX_GAIN == 1e4 and MIN_RATE_LIMIT == 0.01
    node_only = {s.name for s in NODE_PARAMS} - {s.name for s in CONTROLLER_PARAMS}
    # The node's own: its trigger, diagnostics and frame, the lifecycle (h19) and the
    # controller_state decimation (h20); all set at start.
    lifecycle = {'autostart', 'first_input_timeout'}
    assert node_only == {'trigger', 'diagnostics_period', 'diagnostics.hardware_id',
                         'frame_id', 'controller_state_decimation'} | lifecycle
    ro = {s.name for s in NODE_PARAMS if s.read_only}
    assert ro == {'rate_hz', 'trigger', 'diagnostics_period', 'diagnostics.hardware_id',
                  'frame_id', 'actuator_monitor.feedback_topic',
                  'controller_state_decimation'} | lifecycle
    assert SPECS['trigger'].choices == ('timer', 'event', 'state')
    for name in ('fuzzy.u_gain', 'lead.gain', 'fuzzy.e_gain', 'fuzzy.de_gain'):
        assert SPECS[name].low > 0.0, name        # a negative gain inverts the loop
    for loop in ('outer_pid', 'inner_pid'):
        for g in ('kp', 'ki', 'kd'):
            assert (SPECS[f'{loop}.{g}'].low, SPECS[f'{loop}.{g}'].high) == (0.0, MAX_GAIN)
    assert SPECS['watchdog.timeout'].high == 10.0
    assert SPECS['setpoint.min_depth'].low == 0.0 and SPECS['state.max_depth'].low > 0.0
    assert SPECS['state.min_depth'].high == 0.0


def test_the_schema_defaults_are_the_shipped_configuration():
    """config/autopilot.yaml (shipped with the package) holds the schema's defaults: a default
    changed in the code alone is caught here."""
    import yaml

    from auv_depth_control.parameters.files import find_config
    with open(find_config('autopilot.yaml')) as f:
        doc = yaml.safe_load(f)
    block = next(v for k, v in doc.items() if k.endswith('depth_controller'))['ros__parameters']
    assert block == defaults(NODE_PARAMS)


# The safety bounds (issue 18), stated once here as the specification they implement.
SAFETY_BOUNDS = {
    'delta_limit': (0.01, 1.5), 'delta_rate_limit': (0.0, 10.0), 'pitch_limit': (0.01, 1.5),
    'watchdog.timeout': (0.001, 10.0), 'fuzzy.u_gain': (1e-6, 100.0),
    'lead.gain': (1e-6, 100.0), 'fuzzy.e_gain': (1e-6, MAX_GAIN),
    'fuzzy.de_gain': (1e-6, MAX_GAIN), 'state.min_depth': (-1000.0, 0.0),
    'state.max_depth': (0.1, 12000.0), 'setpoint.min_depth': (0.0, 12000.0),
    'setpoint.max_depth': (0.1, 12000.0), 'failsafe.max_depth': (0.1, 12000.0),
    'failsafe.delta_s': (-1.5, 1.5), 'state.max_age': (0.0, 60.0),
    'state.max_future': (0.0, 60.0), 'state.time_jump': (0.0, 3600.0),
    'state.frozen_timeout': (0.0, 3600.0), 'setpoint.timeout': (0.0, 3600.0),
    'fuzzy.default_output': (-100.0, 100.0), 'fuzzy.integral_limit': (0.0, 1.5),
    'fuzzy.integral_gain': (0.0, MAX_GAIN), 'bumpless_time': (0.01, 100.0),
    'feedforward.speed': (1e-3, 100.0), 'rate_hz': (1.0, 1000.0),
    'state.max_abs_pitch': (0.0, 3.141592653589793),
    'failsafe.surfacing_pitch': (0.0, 1.5), 'reference.bandwidth': (1e-3, 100.0),
    'reference.max_rate': (1e-3, 100.0), 'reference.max_accel': (1e-4, 100.0),
    'reference.speed_margin': (0.0, 1.0), 'min_speed': (1e-3, 100.0),
    'lead.time_constant': (1e-6, INF), 'lead.alpha': (1e-6, 0.999999),
    'feedforward.lead_time': (0.0, 100.0), 'integral_band': (0.0, INF),
    'observer.depth_rate_noise': (0.0, 10.0), 'actuator_monitor.outer_gain_exponent': (0.0, 4.0),
    'actuator_monitor.lag_reference_time': (0.0, 100.0), 'limit_cycle.max_level': (1, 20),
}


@pytest.mark.parametrize('name', ['observer.depth_rate_noise',
                                  'actuator_monitor.outer_gain_exponent',
                                  'actuator_monitor.lag_reference_time', 'limit_cycle.max_level'])
def test_a_value_just_beyond_the_range_is_refused_and_the_ends_are_legal(name):
    spec = SPECS[name]
    lo, hi = SAFETY_BOUNDS[name]
    assert check_value(spec, hi) == hi and check_value(spec, lo) == lo
    mid = type(hi)((lo + hi) / 20) if isinstance(hi, int) else (lo + hi) / 20
    assert check_value(spec, mid) == mid
    with pytest.raises(ConfigError, match=f'^{name}: .*above the maximum'):
        check_value(spec, hi + 1 if isinstance(hi, int) else hi * 1.005)


@pytest.mark.parametrize('name', sorted(SAFETY_BOUNDS))
def test_safety_bounds_as_specified(name):
    assert (SPECS[name].low, SPECS[name].high) == SAFETY_BOUNDS[name]
