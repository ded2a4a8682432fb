"""The vehicle-grade controller configuration, as flat parameters (the names the ROS schema will
use), and its DualLoopConfig.

Inner PID from ``design.design(table1, rate_limit=0, max_hf_gain=60)`` (worst case over the
robustness set: PM 50 deg, GM 23 dB, Ms 1.21 with the 0.1 s lag and the hold), rounded; the outer
PD(+I) set by hand below what that design returned (it ran to its ki bound) and checked with
``loop_margins`` and the acceptance runs; the fuzzy scalings make the fuzzy map's small-signal slopes equal
the designed outer PD (e: kp, de: kd), with the output saturating at the pitch limit.
"""

from auv_depth_control.config import default_controller_config
from auv_depth_control.observer import ObserverConfig
from auv_depth_control.reference import ReferenceConfig

__all__ = ['VEHICLE_PARAMS', 'vehicle_config', 'NEW_PARAMS']

# Parameters that exist in today's schema, with vehicle values.
_EXISTING = {
    'mode': 'pid',
    'pitch_limit': 0.25,
    'delta_limit': 0.4,
    'delta_rate_limit': 0.5,
    'inner_pid.kp': 2.58,
    'inner_pid.ki': 2.48,
    'inner_pid.kd': 2.86,
    'inner_pid.derivative_filter': 0.05,
    'inner_pid.anti_windup': 'back_calculation',
    'outer_pid.kp': 0.15,
    'outer_pid.ki': 0.01,
    'outer_pid.kd': 0.3,
    'outer_pid.derivative_filter': 0.0,
    'fuzzy.e_gain': 4.52,
    'fuzzy.de_gain': 6.78,
    'fuzzy.u_gain': 1.33,
    'fuzzy.integral_gain': 0.01,
    'fuzzy.integral_limit': 0.1,
    'lead.gain': 1.0,
    'lead.time_constant': 2.0,
    'lead.alpha': 0.4,
    'feedforward.enabled': True,
    'feedforward.speed': 3.0,
}

# New parameters (name: (value, default in DualLoopConfig = off, unit, bounds)).
NEW_PARAMS = {
    'reference.enabled': (True, False, '', None),
    'reference.bandwidth': (0.55, 0.5, 'rad/s', (1e-3, 100.0)),
    'reference.max_rate': (0.65, 1.0, 'm/s', (1e-3, 100.0)),
    'reference.max_accel': (0.25, 0.1, 'm/s^2', (1e-4, 100.0)),
    'reference.speed_margin': (0.87, 0.0, '', (0.0, 1.0)),
    'observer.enabled': (True, False, '', None),
    'observer.depth_noise': (0.02, 0.02, 'm', (1e-6, 100.0)),
    'observer.pitch_noise': (0.001, 0.001, 'rad', (0.0, 1.0)),
    'observer.pitch_rate_noise': (0.002, 0.002, 'rad/s', (0.0, 10.0)),
    'observer.depth_rate_noise': (0.02, 0.02, 'm/s', (0.0, 10.0)),
    'observer.use_depth_rate': (False, False, '', None),
    'observer.depth_process_noise': (0.01, 0.01, 'm/s/sqrt(Hz)', (0.0, 10.0)),
    'observer.heave_process_noise': (0.004, 0.002, 'm/s/sqrt(s)', (0.0, 10.0)),
    'observer.heave_initial_std': (0.1, 0.1, 'm/s', (0.0, 10.0)),
    'heave_feedforward': (True, False, '', None),
    'speed_scheduling': (True, False, '', None),
    'min_speed': (0.5, 0.5, 'm/s', (1e-3, 100.0)),
    'integral_band': (1.0, 0.0, 'm (0 = always)', (0.0, 1e9)),
    'lead.max_hf_gain': (3.0, 0.0, '(0 = no bound)', (0.0, 1e9)),
    'feedforward.lead_time': (0.5, 0.0, 's', (0.0, 100.0)),
}

VEHICLE_PARAMS = dict(_EXISTING, **{k: v[0] for k, v in NEW_PARAMS.items()})


def vehicle_config(params=None, **overrides):
    """DualLoopConfig of VEHICLE_PARAMS (or ``params``) with overrides by parameter name
    (dots as '__' or given in a dict), e.g. ``vehicle_config(mode='fuzzy')``."""
    p = dict(VEHICLE_PARAMS if params is None else params)
    for k, v in overrides.items():
        p[k.replace('__', '.')] = v
    existing = {k.replace('.', '__'): v for k, v in p.items() if k not in NEW_PARAMS}
    cfg = default_controller_config(**existing)
    ref = ReferenceConfig(enabled=p['reference.enabled'], bandwidth=p['reference.bandwidth'],
                          max_rate=p['reference.max_rate'], max_accel=p['reference.max_accel'],
                          speed_margin=p['reference.speed_margin'])
    obs = ObserverConfig(**{k.split('.', 1)[1]: v for k, v in p.items()
                            if k.startswith('observer.')})
    return cfg.with_changes(reference=ref, observer=obs,
                            heave_feedforward=p['heave_feedforward'],
                            speed_scheduling=p['speed_scheduling'], min_speed=p['min_speed'],
                            integral_band=p['integral_band'],
                            lead_max_hf_gain=p['lead.max_hf_gain'],
                            feedforward_lead_time=p['feedforward.lead_time'])
