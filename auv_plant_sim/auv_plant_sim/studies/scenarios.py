"""The paper's scenarios as data, and the in-process closed-loop simulator.

``run_scenario`` steps the same objects the nodes use: ``DepthPlanePlant`` (auv_plant_sim),
``SetpointGenerator`` and ``DualLoopController``, in the same order as the simulation-time
lockstep over ROS: at each control instant t_k the plant's measurement and the setpoint at t_k
give delta_s[k], which the plant then holds over [t_k, t_k+1).
"""

from dataclasses import dataclass, replace
import math

import numpy as np

from auv_depth_control.dual_loop import DualLoopController
from auv_depth_control.exceptions import ConfigError
from auv_depth_control.setpoint import SetpointConfig, SetpointGenerator
from auv_plant_sim.remus import plant_for
from auv_plant_sim.simulator import (
    ActuatorConfig,
    DisturbanceConfig,
    NoiseConfig,
)
from auv_plant_sim.studies.metrics import (
    actuator_metrics,
    disturbance_metrics,
    error_integrals,
    sinusoid_metrics,
    step_metrics,
)

__all__ = ['Scenario', 'PAPER_SCENARIOS', 'ROBUSTNESS_CASES', 'run_scenario',
           'scenario_metrics', 'scenario_parameters', 'SERIES', 'EXTRA_SERIES']

SERIES = ('t', 'depth_setpoint', 'depth_setpoint_rate', 'depth', 'depth_true', 'depth_rate',
          'pitch', 'pitch_rate', 'pitch_reference', 'fuzzy_output', 'lead_output',
          'delta_s', 'delta_s_actual')
# Recorded too (not part of the paper's series): the vehicle-grade controller's internals.
EXTRA_SERIES = ('reference_depth', 'reference_rate', 'depth_estimate', 'depth_rate_estimate',
                'heave_estimate', 'speed')


@dataclass(frozen=True)
class Scenario:
    name: str
    setpoint: SetpointConfig
    duration: float = 120.0          # s
    initial_depth: float = 0.0       # m
    disturbance: DisturbanceConfig = DisturbanceConfig()
    kind: str = 'step'               # step | sinusoid | disturbance: which metrics apply
    description: str = ''

    def __post_init__(self):
        if not (math.isfinite(self.duration) and self.duration > 0.0):
            raise ConfigError(f'scenario.duration: must be > 0, got {self.duration}')


PAPER_SCENARIOS = {
    'step_pos': Scenario(
        'step_pos', SetpointConfig(initial_depth=0.0, step_times=(0.0,), step_depths=(10.0,)),
        initial_depth=0.0, description='+10 m step: 0 -> 10 m'),
    'step_neg': Scenario(
        'step_neg', SetpointConfig(initial_depth=20.0, step_times=(0.0,), step_depths=(10.0,)),
        initial_depth=20.0, description='-10 m step: 20 -> 10 m'),
    'sinusoid': Scenario(
        'sinusoid', SetpointConfig(profile='sinusoid', sine_offset=10.0, sine_amplitude=5.0,
                                   sine_period=60.0),
        duration=180.0, initial_depth=10.0, kind='sinusoid',
        description='10 + 5 sin(2 pi t / 60) m'),
    'disturbance': Scenario(
        'disturbance', SetpointConfig(initial_depth=0.0, step_times=(0.0,), step_depths=(10.0,)),
        duration=160.0, initial_depth=0.0, kind='disturbance',
        disturbance=DisturbanceConfig(output_depth=2.0, output_depth_start=80.0),
        description='+10 m step, then +2 m output disturbance on the measured depth at 80 s'),
}

# Robustness: every plant coefficient scaled by 0.7 and by 1.3, one at a time and all together.
ROBUSTNESS_CASES = {'nominal': {}}
for _k in ('m_q', 'm_theta', 'm_delta_s', 'u'):
    for _f in (0.7, 1.3):
        ROBUSTNESS_CASES[f'{_k}x{_f}'] = {_k: _f}
for _f in (0.7, 1.3):
    ROBUSTNESS_CASES[f'allx{_f}'] = {'m_q': _f, 'm_theta': _f, 'm_delta_s': _f, 'u': _f}


def run_scenario(scenario, controller_config, model, control_rate=50.0, plant_rate=None,
                 actuator=ActuatorConfig(), noise=NoiseConfig(), record=True,
                 measured_speed=True):
    """Run ``scenario`` in closed loop; returns a dict of numpy arrays (see ``SERIES`` and
    ``EXTRA_SERIES``). The controller gets the measured pitch rate and depth rate, and the
    plant's true forward speed unless ``measured_speed`` is False (it then uses its fallback);
    the paper's controller ignores all three."""
    dt = 1.0 / control_rate
    sub = 1 if plant_rate is None else int(round(plant_rate / control_rate))
    if sub < 1 or abs(sub * control_rate - (plant_rate or control_rate)) > 1e-9:
        raise ConfigError('plant_rate: must be an integer multiple of control_rate')
    plant = plant_for(model, dt / sub, actuator=actuator, disturbance=scenario.disturbance,
                            noise=noise, x0=(0.0, scenario.initial_depth, 0.0))
    ctrl = DualLoopController(controller_config, dt)
    sp = SetpointGenerator(scenario.setpoint)
    n = int(round(scenario.duration * control_rate)) + 1
    rows = np.empty((n, len(SERIES))) if record else None
    extra = np.empty((n, len(EXTRA_SERIES))) if record else None
    for k in range(n):
        t = k * dt
        meas = plant.measure()
        z_ref, z_ref_rate, _ = sp.sample(t)
        delta = ctrl.update(z_ref, meas.depth, meas.pitch, z_ref_rate,
                            pitch_rate=meas.pitch_rate, depth_rate=meas.depth_rate,
                            speed=meas.speed if measured_speed else None)
        if record:
            out = ctrl.last
            extra[k] = (out.reference_depth, out.reference_rate, out.depth_estimate,
                        out.depth_rate_estimate, out.heave_estimate, out.speed)
            rows[k] = (t, z_ref, z_ref_rate, meas.depth, plant.state[1], meas.depth_rate,
                       meas.pitch, meas.pitch_rate, out.pitch_reference, out.fuzzy_output,
                       out.lead_output, delta, plant.delta_s)
        for _ in range(sub):
            plant.step(delta)
    if not record:
        return None
    res = {name: rows[:, i].copy() for i, name in enumerate(SERIES)}
    res.update({name: extra[:, i].copy() for i, name in enumerate(EXTRA_SERIES)})
    return res


def scenario_metrics(scenario, s):
    """The metrics that apply to ``scenario`` for the series ``s`` of one run."""
    t = s['t']
    m = {}
    m.update(actuator_metrics(t, s['delta_s']))
    m.update(error_integrals(t, s['depth_setpoint'] - s['depth_true']))
    sp = scenario.setpoint
    if scenario.kind == 'sinusoid':
        m.update(sinusoid_metrics(t, s['depth_setpoint'], s['depth_true'], sp.sine_period))
        return m
    y0, yf = scenario.initial_depth, sp.step_depths[-1]
    if scenario.kind == 'disturbance':
        d = scenario.disturbance
        pre = t < d.output_depth_start
        m.update(step_metrics(t[pre], s['depth'][pre], y0, yf, sp.step_times[0]))
        m.update(disturbance_metrics(t, s['depth_setpoint'], s['depth'], d.output_depth_start,
                                     band=0.02 * abs(d.output_depth)))
    else:
        m.update(step_metrics(t, s['depth'], y0, yf, sp.step_times[0]))
    return m


def with_duration(scenario, duration):
    return replace(scenario, duration=duration)


def scenario_parameters(scenario):
    """The node parameters that set ``scenario`` up: {node: {name: value}} (ROS types)."""
    sp, d = scenario.setpoint, scenario.disturbance
    return {
        'plant_sim': {
            'initial.depth': float(scenario.initial_depth),
            'sim.duration': float(scenario.duration),
            'disturbance.output_depth': d.output_depth,
            'disturbance.output_depth_start': d.output_depth_start,
            'disturbance.pitch_moment': d.pitch_moment,
            'disturbance.pitch_moment_start': d.pitch_moment_start,
            'disturbance.heave_rate': d.heave_rate,
            'disturbance.heave_rate_start': d.heave_rate_start,
        },
        'setpoint': {
            'profile': sp.profile, 'initial_depth': sp.initial_depth,
            'step_times': [float(v) for v in sp.step_times],
            'step_depths': [float(v) for v in sp.step_depths],
            'sine.offset': sp.sine_offset, 'sine.amplitude': sp.sine_amplitude,
            'sine.period': sp.sine_period, 'max_rate': sp.max_rate,
            'min_depth': sp.min_depth, 'max_depth': sp.max_depth,
        },
    }
