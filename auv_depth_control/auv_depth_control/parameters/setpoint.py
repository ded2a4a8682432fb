"""Parameter schema of the setpoint node and its mapping to the reference generator's config."""

from auv_depth_control.parameters.schema import INF, ParamSpec
from auv_depth_control.setpoint import PROFILES, SetpointConfig

__all__ = ['SETPOINT_PARAMS', 'NODE_PARAMS', 'setpoint_from_params']

SETPOINT_PARAMS = (
    ParamSpec('profile', 'steps', ' | '.join(PROFILES), choices=PROFILES),
    ParamSpec('publish_rate_hz', 50.0, 'setpoint publication rate, Hz', 0.1, 1000.0,
              read_only=True),
    ParamSpec('initial_depth', 0.0, 'reference before the first step, m', -INF, INF),
    ParamSpec('step_times', [0.0], 'step times, s (increasing)', 0.0, INF),
    ParamSpec('step_depths', [10.0], 'depth after each step time, m', -INF, INF),
    ParamSpec('sine.offset', 10.0, 'sinusoid mean depth, m', -INF, INF),
    ParamSpec('sine.amplitude', 5.0, 'sinusoid amplitude, m', 0.0, INF),
    ParamSpec('sine.period', 60.0, 'sinusoid period, s', 1e-3, INF),
    ParamSpec('max_rate', 0.0, 'rate limit of the reference, m/s (0 = off)', 0.0, INF),
    ParamSpec('min_depth', 0.0, 'references are clamped to at least this, m', -INF, INF),
    ParamSpec('max_depth', 100.0, 'references are clamped to at most this, m', -INF, INF),
    ParamSpec('publish_depth_rate', True,
              'send the reference rate as feed-forward: has_depth_rate and depth_rate of '
              'DepthSetpoint'),
)

# Settings of the node itself (how it runs), beside the profile's parameters.
NODE_PARAMS = SETPOINT_PARAMS + (
    ParamSpec('trigger', 'timer', 'timer (publish_rate_hz) | clock (one per /clock message)',
              choices=('timer', 'clock'), read_only=True),
    ParamSpec('time_origin', 0.0, 'clock time that counts as t = 0 of the profile, s; '
              "negative = the node's start time", -1.0, 1e12, read_only=True),
)


def setpoint_from_params(p):
    return SetpointConfig(
        profile=p['profile'], initial_depth=p['initial_depth'],
        step_times=tuple(p['step_times']), step_depths=tuple(p['step_depths']),
        sine_offset=p['sine.offset'], sine_amplitude=p['sine.amplitude'],
        sine_period=p['sine.period'], max_rate=p['max_rate'], min_depth=p['min_depth'],
        max_depth=p['max_depth'])
