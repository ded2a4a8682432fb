"""Parameter schema of the plant simulator node and its mapping to the simulator objects.

Pure Python. The schema type and its checks come from ``auv_depth_control.parameters.schema``.
"""

import math

from auv_depth_control.exceptions import ConfigError
from auv_depth_control.model import (
    model_from_coefficients,
    model_from_matrices,
    model_from_preset,
    PRESETS,
)
from auv_depth_control.parameters.schema import INF, ParamSpec
from auv_plant_sim.remus import HeavePitchModel, NONLINEAR_MODELS, RemusModel
from auv_plant_sim.simulator import (
    ActuatorConfig,
    DisturbanceConfig,
    MAX_DELAY,
    NoiseConfig,
)

__all__ = ['PLANT_PARAMS', 'PLANT_PRESETS', 'plant_from_params']

# The linear presets of the paper and the nonlinear REMUS 100.
PLANT_PRESETS = tuple(sorted(PRESETS)) + ('remus100',)

PLANT_PARAMS = (
    ParamSpec('model.source', 'preset', 'preset | coefficients | matrices | heave_pitch '
              '(an identified heave-pitch fit, model.heave_pitch.*: what identify writes)',
              choices=('preset', 'coefficients', 'matrices', 'heave_pitch'), read_only=True),
    ParamSpec('model.preset', 'table1', 'plant preset: ' + ', '.join(PLANT_PRESETS)
              + ' (remus100: the nonlinear REMUS 100 depth plane, parameters remus.*; the '
              'others are linear)', choices=PLANT_PRESETS, read_only=True),
    ParamSpec('model.Iyy', 3.45, 'pitch moment of inertia, kg m^2', 1e-6, INF, read_only=True),
    ParamSpec('model.M_qdot', -4.88, 'added inertia M_qdot, kg m^2', -INF, INF, read_only=True),
    ParamSpec('model.M_q', -6.87, 'pitch damping M_q, N m s', -INF, INF, read_only=True),
    ParamSpec('model.M_theta', -5.77, 'pitch restoring M_theta, N m', -INF, INF,
              read_only=True),
    ParamSpec('model.M_delta_s', -3.46, 'stern-plane moment M_delta_s, N m/rad', -INF, INF,
              read_only=True),
    ParamSpec('model.U', 3.0, 'forward speed, m/s', 1e-6, INF, read_only=True),
    ParamSpec('model.A', [-0.825, 0.0, -0.693, 0.0, 0.0, -3.0, 1.0, 0.0, 0.0],
              'A (3x3 row major, state [q, z, theta]) when model.source = matrices',
              read_only=True),
    ParamSpec('model.B', [-0.415, 0.0, 0.0], 'B (3) when model.source = matrices',
              read_only=True),
    # An identified heave-pitch fit (identify's plant_<U>.yaml): the REMUS 100 at 1.5 m/s as
    # identified from a multisine run, as the example values.
    ParamSpec('model.heave_pitch.speed', 1.5, 'forward speed of the fit, m/s', 1e-6, INF,
              read_only=True),
    ParamSpec('model.heave_pitch.A', [-0.7786, 0.588, 0.0204, 4.428, -0.4803, -0.7018,
                                      0.0, 1.0, 0.0],
              'A (3x3 row major, states [w, q, theta]) when model.source = heave_pitch',
              read_only=True),
    ParamSpec('model.heave_pitch.B', [-0.2822, -1.587, 0.0], 'B (3), stern plane',
              read_only=True),
    ParamSpec('model.heave_pitch.drag', [-2.134, 0.6649, 5.938, -23.14],
              'cross-flow drag [Z_ww, Z_qq, M_ww, M_qq] (per w|w|, q|q|)', read_only=True),
    ParamSpec('model.heave_pitch.depth_row', [1.0, -1.5],
              'z_dot = a_zw w + a_ztheta theta: [a_zw, a_ztheta]', read_only=True),
    ParamSpec('model.scale.m_q', 1.0, 'scale factor on M_q (robustness studies)', 1e-3, 1e3,
              read_only=True),
    ParamSpec('model.scale.m_theta', 1.0, 'scale factor on M_theta', 1e-3, 1e3, read_only=True),
    ParamSpec('model.scale.m_delta_s', 1.0, 'scale factor on M_delta_s', 1e-3, 1e3,
              read_only=True),
    ParamSpec('model.scale.u', 1.0, 'scale factor on U in z_dot = -U theta', 1e-3, 1e3,
              read_only=True),
    ParamSpec('sim.rate_hz', 100.0, 'integration rate, Hz (wall-clock mode)', 1.0, 10000.0,
              read_only=True),
    ParamSpec('sim.publish_rate_hz', 50.0, 'state publication rate, Hz; in sim-time mode the '
              'lockstep period', 1.0, 10000.0, read_only=True),
    ParamSpec('sim.clock_mode', 'wall', 'wall (real time) | sim (publish /clock, lockstep)',
              choices=('wall', 'sim'), read_only=True),
    ParamSpec('sim.duration', 0.0, 'sim-time mode: stop after this many seconds (0 = never)',
              0.0, INF, read_only=True),
    ParamSpec('sim.lockstep_timeout', 1.0, 'sim-time mode: wall seconds to wait for a command '
              'before stepping with the last one held', 0.01, INF, read_only=True),
    ParamSpec('sim.wait_for_subscribers', 1, 'sim-time mode: start once the state topic has '
              'this many subscribers and delta_s_cmd a publisher', 0, 1000, read_only=True),
    # Lockstep participants (h20, issue 18/20): who the plant waits for, and for how long.
    ParamSpec('sim.recorders', '', 'sim-time mode: comma-separated node names (relative to '
              "the plant's namespace, or absolute) of the recorders and probes that publish "
              'recorder_progress; the plant starts once each reports matched and steps only '
              'while each keeps up; reports from other names are refused', read_only=True),
    ParamSpec('sim.recorder_stall_limit', 30.0, 'sim-time mode: wall seconds the plant waits '
              'for a participant that falls behind (a WARN every second) before it stops the '
              'run with an ERROR (the bag is then marked incomplete)', 0.1, INF, read_only=True),
    ParamSpec('initial.depth', 0.0, 'initial depth, m', -INF, INF, read_only=True),
    ParamSpec('initial.pitch', 0.0, 'initial pitch, rad', -math.pi, math.pi, read_only=True),
    ParamSpec('actuator.limit', 0.4, '|delta_s| limit, rad (0 = the ideal actuator of the '
              'paper; commands beyond pi/2, the mechanical range, are refused whatever it is)',
              0.0, math.pi / 2, read_only=True),
    ParamSpec('actuator.rate_limit', 0.5, 'delta_s rate limit, rad/s (0 = off)', 0.0, INF,
              read_only=True),
    ParamSpec('actuator.time_constant', 0.1, 'first-order actuator lag, s (0 = off)', 0.0, INF,
              read_only=True),
    ParamSpec('actuator.delay', 0.0, 'transport delay of the command (servo plus bus) before '
              'the limits and the lag, s (0 = off; any value, not only whole plant steps)',
              0.0, MAX_DELAY, read_only=True),
    ParamSpec('actuator.stuck_after', -1.0, 'fault: from this time on the stern plane stays '
              'where it is whatever the command, s (< 0 = never)', -1.0, INF, read_only=True),
    # Fin feedback: the measured stern-plane angle on joint_states (auv_plant_sim/fin_encoder).
    ParamSpec('fin_feedback.enabled', True, 'publish the measured stern-plane angle '
              '(sensor_msgs/JointState on joint_states, at the state rate)', read_only=True),
    ParamSpec('fin_feedback.joint_name', 'stern_plane', 'name of the joint in joint_states',
              read_only=True),
    ParamSpec('fin_feedback.noise_std', 0.0, 'encoder noise std, rad', 0.0, 1.0,
              read_only=True),
    ParamSpec('fin_feedback.resolution', 0.0, 'encoder resolution (quantisation step), rad '
              '(0 = continuous)', 0.0, 1.0, read_only=True),
    ParamSpec('actuator.command_timeout', 0.5, 'wall-clock mode: with no command for this '
              'long, apply actuator.failsafe_command (the actuator-side failsafe), s (0 = off)',
              0.0, INF, read_only=True),
    ParamSpec('actuator.failsafe_command', 0.0, 'stern-plane angle applied after the command '
              'timeout, rad', -1.5, 1.5, read_only=True),
    ParamSpec('noise.depth_std', 0.0, 'depth sensor noise std, m', 0.0, INF, read_only=True),
    ParamSpec('noise.depth_bias', 0.0, 'depth sensor bias, m', -INF, INF, read_only=True),
    ParamSpec('noise.seed', 0, 'noise seed', 0, 2 ** 31 - 1, read_only=True),
    ParamSpec('noise.pitch_std', 0.0, 'pitch sensor noise std, rad', 0.0, INF, read_only=True),
    ParamSpec('noise.pitch_rate_std', 0.0, 'pitch-rate sensor noise std, rad/s', 0.0, INF,
              read_only=True),
    ParamSpec('noise.depth_delay', 0.0, 'depth sensor delay: it reports the true depth of '
              't - depth_delay, s (0 = off)', 0.0, MAX_DELAY, read_only=True),
    ParamSpec('noise.depth_resolution', 0.0, 'quantisation step of the reported depth, after '
              'noise, m (0 = off)', 0.0, INF, read_only=True),
    ParamSpec('disturbance.output_depth', 0.0, 'step added to the measured depth, m',
              -INF, INF, read_only=True),
    ParamSpec('disturbance.output_depth_start', 0.0, 'its start time, s', 0.0, INF,
              read_only=True),
    ParamSpec('disturbance.pitch_moment', 0.0, 'pitch-moment step, N m', -INF, INF,
              read_only=True),
    ParamSpec('disturbance.pitch_moment_start', 0.0, 'its start time, s', 0.0, INF,
              read_only=True),
    ParamSpec('disturbance.heave_rate', 0.0, 'constant sinking rate, m/s (positive down)',
              -INF, INF, read_only=True),
    ParamSpec('disturbance.heave_rate_start', 0.0, 'its start time, s', 0.0, INF,
              read_only=True),
    ParamSpec('disturbance.speed_scale', 1.0, 'linear presets: forward speed x this from '
              'disturbance.speed_scale_start on (a speed change during the run)', 1e-3, 10.0,
              read_only=True),
    ParamSpec('disturbance.speed_scale_start', 0.0, 'its start time, s', 0.0, INF,
              read_only=True),
    ParamSpec('disturbance.wave_amplitude', 0.0, 'regular heave wave: amplitude of the '
              'vertical water velocity A sin(2 pi t / T) from t = 0, m/s (0 = off)', 0.0, 10.0,
              read_only=True),
    ParamSpec('disturbance.wave_period', 0.0, 'its period T, s (> 0 when wave_amplitude is '
              'set)', 0.0, INF, read_only=True),
    # The nonlinear REMUS 100 (model.preset remus100); see auv_plant_sim/remus.py.
    ParamSpec('remus.speed', 1.5, 'commanded forward speed, m/s', 0.0, 5.0, read_only=True),
    ParamSpec('remus.speed_time_constant', 5.0, 'surge first-order time constant, s '
              '(0 = speed prescribed exactly)', 0.0, 1000.0, read_only=True),
    ParamSpec('remus.speed_step_time', -1.0, 'time of a step of the speed command, s '
              '(< 0 = none)', -1.0, INF, read_only=True),
    ParamSpec('remus.speed_step_value', 1.5, 'speed commanded after that step, m/s', 0.0, 5.0,
              read_only=True),
    ParamSpec('remus.fin.stall_angle', round(math.radians(20.0), 6), 'stern-plane stall angle, '
              'rad (an engineering estimate, not from Prestero)', 0.0, math.pi / 2,
              read_only=True),
    ParamSpec('remus.fin.post_stall_slope', 0.5, 'lift drop beyond stall (0 = lift saturates)',
              0.0, 10.0, read_only=True),
    ParamSpec('remus.trim.buoyancy_offset', 0.0, 'B - W, N (positive: buoyant)', -100.0, 100.0,
              read_only=True),
    ParamSpec('remus.trim.pitch_moment', 0.0, 'constant pitch moment, N m (positive nose up)',
              -50.0, 50.0, read_only=True),
)


def plant_from_params(p):
    """(model, actuator, disturbance, noise, x0) from a flat dict of PLANT_PARAMS values."""
    src = p['model.source']
    if src == 'preset' and p['model.preset'] == 'remus100':
        model = RemusModel(speed=p['remus.speed'],
                           speed_time_constant=p['remus.speed_time_constant'],
                           step_time=p['remus.speed_step_time'],
                           step_speed=p['remus.speed_step_value'],
                           stall_angle=p['remus.fin.stall_angle'],
                           post_stall_slope=p['remus.fin.post_stall_slope'],
                           buoyancy_offset=p['remus.trim.buoyancy_offset'],
                           pitch_trim_moment=p['remus.trim.pitch_moment'])
    elif src == 'preset':
        model = model_from_preset(p['model.preset'])
    elif src == 'coefficients':
        model = model_from_coefficients(p['model.Iyy'], p['model.M_qdot'], p['model.M_q'],
                                        p['model.M_theta'], p['model.M_delta_s'], p['model.U'])
    elif src == 'heave_pitch':
        try:
            model = HeavePitchModel(
                speed=p['model.heave_pitch.speed'], a=tuple(p['model.heave_pitch.A']),
                b=tuple(p['model.heave_pitch.B']), drag=tuple(p['model.heave_pitch.drag']),
                depth_row=tuple(p['model.heave_pitch.depth_row']),
                name=f'identified@{p["model.heave_pitch.speed"]:g}')
        except ConfigError as e:
            raise ConfigError(f'model.{e}') from None
    else:
        try:
            model = model_from_matrices(p['model.A'], p['model.B'])
        except ConfigError as e:
            raise ConfigError(f'model.{e}') from None
    if not isinstance(model, NONLINEAR_MODELS):
        model = model.scaled(p['model.scale.m_q'], p['model.scale.m_theta'],
                             p['model.scale.m_delta_s'], p['model.scale.u'])
    actuator = ActuatorConfig(p['actuator.limit'], p['actuator.rate_limit'],
                              p['actuator.time_constant'], p['actuator.delay'],
                              p['actuator.stuck_after'])
    disturbance = DisturbanceConfig(
        p['disturbance.output_depth'], p['disturbance.output_depth_start'],
        p['disturbance.pitch_moment'], p['disturbance.pitch_moment_start'],
        p['disturbance.heave_rate'], p['disturbance.heave_rate_start'],
        p['disturbance.speed_scale'], p['disturbance.speed_scale_start'],
        p['disturbance.wave_amplitude'], p['disturbance.wave_period'])
    noise = NoiseConfig(p['noise.depth_std'], p['noise.depth_bias'], int(p['noise.seed']),
                        p['noise.pitch_std'], p['noise.pitch_rate_std'], p['noise.depth_delay'],
                        p['noise.depth_resolution'])
    return model, actuator, disturbance, noise, (0.0, p['initial.depth'], p['initial.pitch'])
