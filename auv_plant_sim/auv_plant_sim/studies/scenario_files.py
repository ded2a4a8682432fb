"""Scenarios from YAML files, for the experiment tool (pure: no ROS).

A scenario file maps names to scenarios; each one gives the run's length, the initial depth,
the reference (by the setpoint node's parameter names) and the disturbances (by the plant's
``disturbance.*`` names without the prefix). Everything left out takes the schema default.

    scenarios:
      dive_30:
        description: 0 -> 30 m at 0.5 m/s
        duration: 150.0          # s of simulation time
        initial_depth: 0.0       # m
        kind: step               # step | sinusoid | disturbance: which metrics apply
        setpoint: {profile: steps, step_times: [0.0], step_depths: [30.0], max_rate: 0.5}
        disturbance: {heave_rate: 0.05, heave_rate_start: 60.0}
"""

from dataclasses import fields

import yaml

from auv_depth_control.exceptions import ConfigError
from auv_depth_control.parameters.schema import check_value, defaults
from auv_depth_control.parameters.setpoint import setpoint_from_params, SETPOINT_PARAMS
from auv_plant_sim.simulator import DisturbanceConfig
from auv_plant_sim.studies.scenarios import Scenario

__all__ = ['KINDS', 'load_scenarios', 'scenarios_from_dict']

KINDS = ('step', 'sinusoid', 'disturbance')
_TOP = ('description', 'duration', 'initial_depth', 'kind', 'setpoint', 'disturbance')
# The reference only: how the node publishes (rate, feed-forward) comes from the params files.
_SETPOINT = {s.name: s for s in SETPOINT_PARAMS
             if s.name not in ('publish_rate_hz', 'publish_depth_rate')}
_DISTURBANCE = tuple(f.name for f in fields(DisturbanceConfig))


def _scenario(name, d):
    if not isinstance(d, dict):
        raise ConfigError(f'{name}: a scenario is a mapping, got {d!r}')
    unknown = sorted(set(d) - set(_TOP))
    if unknown:
        raise ConfigError(f'{name}: unknown keys {unknown} (known: {list(_TOP)})')
    sp = dict(d.get('setpoint') or {})
    bad = sorted(set(sp) - set(_SETPOINT))
    if bad:
        raise ConfigError(f'{name}.setpoint: unknown parameters {bad}')
    values = defaults(_SETPOINT.values())
    for k, v in sp.items():
        try:
            values[k] = check_value(_SETPOINT[k], v)
        except (TypeError, ValueError) as e:
            raise ConfigError(f'{name}.setpoint.{e}') from None
    dist = dict(d.get('disturbance') or {})
    bad = sorted(set(dist) - set(_DISTURBANCE))
    if bad:
        raise ConfigError(f'{name}.disturbance: unknown parameters {bad} '
                          f'(known: {list(_DISTURBANCE)})')
    kind = d.get('kind', 'step')
    if kind not in KINDS:
        raise ConfigError(f'{name}.kind: {kind!r} is not one of {list(KINDS)}')
    try:
        setpoint = setpoint_from_params(values)
        disturbance = DisturbanceConfig(**{k: float(v) for k, v in dist.items()})
        return Scenario(name, setpoint, duration=float(d.get('duration', 120.0)),
                        initial_depth=float(d.get('initial_depth', 0.0)),
                        disturbance=disturbance, kind=kind,
                        description=str(d.get('description', '')))
    except ConfigError as e:
        raise ConfigError(f'{name}: {e}') from None
    except (TypeError, ValueError) as e:
        raise ConfigError(f'{name}: {e}') from None


def scenarios_from_dict(doc, source='<dict>'):
    """{name: Scenario} of a parsed scenario file."""
    if not isinstance(doc, dict) or not isinstance(doc.get('scenarios'), dict):
        raise ConfigError(f'{source}: expected a top-level "scenarios:" mapping')
    out = {}
    for name, d in doc['scenarios'].items():
        name = str(name)
        if not name or '__' in name or '/' in name:
            raise ConfigError(f'{source}: scenario name {name!r} must be non-empty, without '
                              '"__" or "/" (it names the bag)')
        out[name] = _scenario(name, d)
    if not out:
        raise ConfigError(f'{source}: no scenarios')
    return out


def load_scenarios(paths):
    """{name: Scenario} of the files, in order; a later file's scenario replaces an earlier
    one of the same name."""
    out = {}
    for path in paths:
        with open(path) as f:
            out.update(scenarios_from_dict(yaml.safe_load(f), path))
    return out
