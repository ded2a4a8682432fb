"""Parameter schema of the depth_controller node and its mapping to the core objects.

Each parameter is declared once here (name, default, description, bounds); the nodes declare
them from these lists and ``config/*.yaml`` sets them. ``controller_from_params`` validates a
complete set as a whole and raises ConfigError('<parameter>: <reason>').
"""

from dataclasses import dataclass
import math

from auv_depth_control.dual_loop import DualLoopConfig, GainSchedule, MODES
from auv_depth_control.exceptions import ConfigError
from auv_depth_control.fuzzy import MF_KINDS, PAPER_FUZZY
from auv_depth_control.lead import LeadConfig
from auv_depth_control.observer import ObserverConfig
from auv_depth_control.parameters.schema import defaults, INF, ParamSpec
from auv_depth_control.pid import ANTI_WINDUP, DERIVATIVE_ON, PidGains
from auv_depth_control.reference import ReferenceConfig

__all__ = ['CONTROLLER_PARAMS', 'MAX_GAIN', 'MIN_RATE_LIMIT', 'NODE_PARAMS', 'NodeSettings',
           'PAPER_UNSET', 'controller_from_params', 'default_controller_config',
           'monitor_from_params', 'paper_controller_config']

# Parameters added after config/paper.yaml was frozen (that file must stay bit-identical): it
# does not set them, and their schema defaults are what the paper's runs used.
PAPER_UNSET = ('outer_pid.derivative_on', 'inner_pid.derivative_on')

# The vehicle configuration's loop gains (the defaults). Inner PID: 0.7 x what
# ``loop_design --design`` gives on table1 (rate_limit=0, max_hf_gain=60: kp 2.58, ki 2.48,
# kd 2.86), so that the same gains also hold the REMUS 100 at 2.5 m/s, where the fin moment is
# 11 times table1's and the stern plane's rate limit would otherwise limit-cycle
# (docs/acceptance_findings.md); outer PD(+I) set below what that design returned and checked
# with ``loop_margins`` and the acceptance runs. The paper's Ziegler-Nichols gains (zn_tune
# --preset table1) are in config/paper.yaml.
# Safety bounds (issue 18): every gain has a sign (a negative one inverts the loop) and a range.
MAX_GAIN = 1e4          # PID gains: beyond this the loop is a bang-bang switch on noise
MIN_RATE_LIMIT = 0.01   # rad/s: the smallest delta_s rate limit (0 = off); 0.4 rad in 40 s

_INNER = dict(kp=1.806, ki=1.736, kd=2.002, derivative_filter=0.05)
_OUTER = dict(kp=0.15, ki=0.01, kd=0.3, derivative_filter=0.0)
# The inner PID scheduled over U (issue 17; the dual loop interpolates linearly, clamped):
# ``loop_design --design-schedule`` (design.scaled_schedule): the fixed gains above, which suit
# the REMUS 100 up to 1.5 m/s, carried to each speed by the fin's authority (|G| at the inner
# crossover, ~U^2), never above the fixed gains, and never below 0.5x them (the 2.5 m/s point:
# the authority's 0.36x loses the heave-pitch mode, a 3-8 cm hold; 0.5x holds 1.1-2.5 cm with
# the 80 ms delay and the 0.2 rad/s fin, measured: docs/schedule.md); 3 m/s (table1's speed)
# keeps them, so table1 runs as before. Off by default (docs/schedule.md: it costs table1's
# issue-9 robustness case U x0.7). Margins at each point: docs/margins.md.
_SCHEDULE = dict(speeds=[0.8, 1.0, 1.5, 2.0, 2.5, 3.0],
                 kp=[1.806, 1.806, 1.806, 1.0211, 0.903, 1.806],
                 ki=[1.736, 1.736, 1.736, 0.9815, 0.868, 1.736],
                 kd=[2.002, 2.002, 2.002, 1.1319, 1.001, 2.002])
# Pitch envelope (issue 17): the look-ahead and gain that keep the actual pitch of a 10 m
# step within pitch_limit + 2 deg on the REMUS 100 at 0.8-2.5 m/s (docs/acceptance_envelope.md).
_GUARD = dict(time=1.5, gain=2.0)
# The pitch the REMUS 100's stern plane can hold in a steady dive (design.holdable_pitch with
# the fin at 0.4 - 0.1 rad, post-stall lift included; 1.5 = any: the fin can loop it). Below
# ~0.65 m/s it is less than pitch_limit: the reference plans the dive rate from it there.
_HOLD = dict(speeds=[0.5, 0.6, 0.8, 1.0, 1.5],
             pitch=[0.1571, 0.2273, 0.4121, 0.6763, 1.5])
# Observer depth noise over speed (issue 17, low-speed fin activity): the filter trusts the
# depth less below the design speed, as (2 / U)^1.8 (docs/waves.md; first 3 m/s and 1.25,
# changed in 4ee7cc0).
_NOISE_SCHEDULE = dict(speed=2.0, exponent=1.8)
# In force only with ``inner_pid.schedule.enabled`` (and speed_scheduling): a ROS parameter
# cannot hold an empty list (rcl types an empty array as bytes), so "no schedule" is a flag,
# not an empty table.


def _pid_specs(loop, gains, what, anti_windup='back_calculation'):
    return (
        ParamSpec(f'{loop}.kp', gains['kp'], f'{what} proportional gain (>= 0: a negative '
                  'gain inverts the loop)', 0.0, MAX_GAIN),
        ParamSpec(f'{loop}.ki', gains['ki'], f'{what} integral gain, per s (>= 0)', 0.0,
                  MAX_GAIN),
        ParamSpec(f'{loop}.kd', gains['kd'], f'{what} derivative gain, s (>= 0)', 0.0,
                  MAX_GAIN),
        ParamSpec(f'{loop}.derivative_filter', gains['derivative_filter'],
                  f'{what} derivative filter time constant, s', 0.0, INF),
        ParamSpec(f'{loop}.anti_windup', anti_windup, 'none | clamp | back_calculation',
                  choices=ANTI_WINDUP),
        ParamSpec(f'{loop}.tracking_time', 0.0,
                  'back-calculation time constant, s (0 = sqrt(Ti Td) or Ti)', 0.0, INF),
        # h21 (textbook PID): added after config/paper.yaml froze; the default is the form
        # that file ran with (PAPER_UNSET).
        ParamSpec(f'{loop}.derivative_on', 'measurement',
                  'measurement (no kick on setpoint steps) | error (the textbook ISA/parallel '
                  "form, MATLAB/Simulink's PID Controller block)", choices=DERIVATIVE_ON),
    )


def _fuzzy_var_specs(var, unit):
    d = PAPER_FUZZY[var]
    return (
        ParamSpec(f'fuzzy.{var}.universe', list(d['universe']),
                  f'[lo, hi] of {var} ({unit}); inputs are clipped to it'),
        ParamSpec(f'fuzzy.{var}.labels', list(d['labels']), f'labels of the {var} sets'),
        ParamSpec(f'fuzzy.{var}.types', list(d['types']), 'one type per set: '
                  + ', '.join(sorted(MF_KINDS)), choices=tuple(sorted(MF_KINDS))),
        ParamSpec(f'fuzzy.{var}.points', list(d['points']),
                  "the sets' points in order (triangle 3, trapezoid 4, shoulders 2)"),
    )


CONTROLLER_PARAMS = (
    ParamSpec('mode', 'pid', 'outer loop: ' + ' | '.join(MODES), choices=MODES),
    ParamSpec('rate_hz', 50.0, 'control rate, Hz', 1.0, 1000.0, read_only=True),
    ParamSpec('pitch_limit', 0.31, 'limit on the pitch reference, rad', 0.01, 1.5),
    ParamSpec('delta_limit', 0.4, 'limit on |delta_s|, rad', 0.01, 1.5),
    ParamSpec('delta_rate_limit', 0.5, 'limit on the delta_s rate, rad/s (0 = off; else at least '
              f'{MIN_RATE_LIMIT}: a smaller one freezes the command)', 0.0, 10.0),
    ParamSpec('bumpless_time', 2.0, 'decay time of the bumpless-transfer offset, s', 0.01, 100.0),
    ParamSpec('fuzzy.e_gain', 4.52, 'scaling of the depth error into the e universe, 1/m '
              '(> 0)', 1e-6, MAX_GAIN),
    ParamSpec('fuzzy.de_gain', 6.78, 'scaling of the error rate into the de universe, s/m '
              '(> 0)', 1e-6, MAX_GAIN),
    ParamSpec('fuzzy.u_gain', 1.33, 'scaling of the fuzzy output, rad per unit (> 0: a negative '
              'gain inverts the loop)', 1e-6, 100.0),
    ParamSpec('fuzzy.de_filter', 0.0, 'filter time constant on the error rate, s', 0.0, INF),
    ParamSpec('fuzzy.default_output', 0.0, 'output when no rule fires (within the u universe)',
              -100.0, 100.0),
    ParamSpec('fuzzy.integral_gain', 0.01, 'integral action on e in the fuzzy outer loop, '
              'rad/(m s) (0 = off, as in the paper)', 0.0, MAX_GAIN),
    ParamSpec('fuzzy.integral_limit', 0.1, 'limit of that integral term, rad', 0.0, 1.5),
    *_fuzzy_var_specs('e', 'e_gain * m'),
    *_fuzzy_var_specs('de', 'de_gain * m/s'),
    *_fuzzy_var_specs('u', 'unit of fuzzy output'),
    ParamSpec('fuzzy.rules', list(PAPER_FUZZY['rules']),
              'rule table: one string per e set, the output labels for each de set'),
    ParamSpec('lead.gain', 1.0, 'lead gain K (> 0: a negative gain inverts the loop)', 1e-6,
              100.0),
    ParamSpec('lead.time_constant', 2.0, 'lead T, s', 1e-6, INF),
    ParamSpec('lead.alpha', 0.4, 'lead alpha, 0 < alpha < 1', 1e-6, 0.999999),
    ParamSpec('lead.max_hf_gain', 3.0, 'refuse a lead whose high-frequency gain |K| / alpha '
              'exceeds this (0 = no bound)', 0.0, INF),
    # Outer: clamp (conditional integration), the vehicle loop's behaviour since the observer
    # path (integral held while the pitch reference saturates in the direction it pushes).
    *_pid_specs('outer_pid', _OUTER, 'depth PID (mode pid)', anti_windup='clamp'),
    *_pid_specs('inner_pid', _INNER, 'pitch PID'),
    # -- inner loop scheduled over forward speed (issue 17): the table (h17c's values) --
    ParamSpec('inner_pid.schedule.enabled', False, 'with speed_scheduling: the inner PID '
              'gains follow the table below over the measured speed (linear interpolation, '
              'clamped at its ends) instead of inner_pid.kp/ki/kd; false = fixed gains'),
    ParamSpec('inner_pid.schedule.speeds', _SCHEDULE['speeds'], 'forward speeds of the inner '
              'PID table, m/s, strictly increasing', 1e-3, 100.0),
    ParamSpec('inner_pid.schedule.kp', _SCHEDULE['kp'], 'inner proportional gain at each '
              'speed', 0.0, INF),
    ParamSpec('inner_pid.schedule.ki', _SCHEDULE['ki'], 'inner integral gain at each speed, '
              'per s (all 0 or all > 0)', 0.0, INF),
    ParamSpec('inner_pid.schedule.kd', _SCHEDULE['kd'], 'inner derivative gain at each speed, '
              's (all 0 or all > 0)', 0.0, INF),
    ParamSpec('feedforward.enabled', True, 'add theta_ff = -(z_ref_rate + T z_ref_accel) / U'),
    ParamSpec('feedforward.speed', 3.0, 'U for the feed-forward (and the design speed of the '
              'scheduled gains), m/s', 1e-3, 100.0),
    ParamSpec('feedforward.lead_time', 0.7, 'T of the reference-acceleration term, s',
              0.0, 100.0),
    ParamSpec('heave_feedforward', True, "add the observer's heave estimate w / U to the pitch "
              'feed-forward (needs observer.enabled)'),
    ParamSpec('speed_scheduling', True, 'use the measured forward speed (state.speed) in the '
              'feed-forward, observer and reference, and scale the outer loop by U_design / U'),
    # 1.0 (issue 17, h17p): below it the loop runs its 1.0 m/s laws. Scheduled further down,
    # the outer gain (x U0 / U) kept rising while the inner loop slows with the fin's moment
    # (~U^2); the REMUS at 0.8 m/s held 3.4-4.7 cm with 0.10-0.12 rad/s of fin against
    # 2.4-3.2 cm and 0.08-0.12 with the floor at 1.0 (docs/schedule.md); 1.0 m/s and up,
    # table1 (2.1-3.9 m/s) and the paper (scheduling off) are unchanged.
    ParamSpec('min_speed', 1.0, 'floor of the measured speed used by the scheduling, m/s',
              1e-3, 100.0),
    ParamSpec('integral_band', 0.5, 'the outer loop integrates only while |e| < this, m '
              '(0 = always)', 0.0, INF),
    # Pitch envelope (issue 17, h17d): a limit on the actual pitch (dual_loop.py), and the
    # dive rate planned from the pitch the fin can hold (reference.py, design.holdable_pitch).
    ParamSpec('pitch_guard.time', _GUARD['time'], 'pitch envelope: look-ahead T, s, of the '
              'predicted pitch theta + T q; beyond pitch_limit it pulls the bound of the pitch '
              'reference back (0 = off: the limit acts on the reference only)', 0.0, 10.0),
    ParamSpec('pitch_guard.gain', _GUARD['gain'], 'pitch envelope: rad of pitch reference '
              'taken back per rad of predicted excess over pitch_limit', 0.0, 100.0),
    ParamSpec('pitch_guard.brake', 0.0, 'pitch envelope: x the time the fin needs to swing '
              'back through zero at delta_rate_limit (the rate the monitor estimates once it has '
              'de-rated it), added to pitch_guard.time on the side the fin pushes (0 = off)',
              0.0, 10.0),
    ParamSpec('reference.hold_pitch.enabled', True, 'with reference.speed_margin and '
              'speed_scheduling: the dive rate is planned from min(pitch_limit, the pitch the fin '
              'can hold at U) (the table below) instead of pitch_limit alone'),
    ParamSpec('reference.hold_pitch.speeds', _HOLD['speeds'], 'forward speeds of the '
              'holdable-pitch table, m/s, strictly increasing', 1e-3, 100.0),
    ParamSpec('reference.hold_pitch.pitch', _HOLD['pitch'], 'pitch the fin can hold in a steady '
              'dive at each speed, rad (loop_design --holdable)', 1e-3, 1.5),
    ParamSpec('reference.enabled', True, 'shape the depth target with the reference model '
              '(rate and acceleration limits); off = follow the setpoint as given'),
    ParamSpec('reference.bandwidth', 0.55, 'natural frequency of the critically damped '
              'reference filter, rad/s', 1e-3, 100.0),
    ParamSpec('reference.max_rate', 0.65, 'limit of the reference depth rate, m/s', 1e-3, 100.0),
    ParamSpec('reference.max_accel', 0.25, 'limit of the reference acceleration, m/s^2',
              1e-4, 100.0),
    ParamSpec('reference.speed_margin', 0.87, 'rate limit <= margin U sin(pitch_limit) '
              '(0 = max_rate only)', 0.0, 1.0),
    ParamSpec('observer.enabled', True, 'estimate depth, depth rate and heave with the Kalman '
              'filter and feed the loops its estimates (off = raw measurements)'),
    ParamSpec('observer.depth_noise', 0.02, 'std of the depth measurement, m', 1e-6, 100.0),
    ParamSpec('observer.pitch_noise', 0.001, 'std of the pitch measurement, rad', 0.0, 1.0),
    ParamSpec('observer.pitch_rate_noise', 0.002, 'std of the pitch-rate measurement, rad/s',
              0.0, 10.0),
    ParamSpec('observer.depth_rate_noise', 0.02, 'std of a measured depth rate, m/s',
              0.0, 10.0),
    ParamSpec('observer.use_depth_rate', False, "fuse the state's depth_rate (when a "
              'navigation system measures it)'),
    ParamSpec('observer.depth_process_noise', 0.01, 'unmodelled depth motion, m/s/sqrt(Hz)',
              0.0, 10.0),
    ParamSpec('observer.heave_process_noise', 0.006, 'random walk of the heave disturbance, '
              'm/s/sqrt(s)', 0.0, 10.0),
    ParamSpec('observer.heave_initial_std', 0.1, 'std of the heave estimate after a reset, m/s',
              0.0, 10.0),
    ParamSpec('observer.depth_noise_speed', _NOISE_SCHEDULE['speed'], 'below this forward '
              'speed the depth noise the filter assumes grows as depth_noise (speed / U)^'
              'depth_noise_exponent (the outer gain grows as 1/U: less fin activity at low '
              'speed), m/s (0 = off)', 0.0, 100.0),
    ParamSpec('observer.depth_noise_exponent', _NOISE_SCHEDULE['exponent'], 'exponent of that '
              'schedule', 0.0, 4.0),
    ParamSpec('observer.wave_enabled', False, 'wave filtering: a wave oscillator in the '
              'filter takes the wave-frequency depth motion out of the depth and rate the loops '
              'use (they neither chase nor amplify waves)'),
    ParamSpec('observer.wave_period', 8.0, 'centre period of the wave model, s', 0.5, 100.0),
    ParamSpec('observer.wave_damping', 0.5, 'relative damping of the wave oscillator (its '
              'band: larger = wider)', 0.01, 2.0),
    ParamSpec('observer.wave_std', 0.1, 'std of the wave heave velocity, m/s', 1e-4, 10.0),
    ParamSpec('observer.wave_feedforward', 0.0, 'with the wave model: add this fraction of the '
              'estimated wave heave rate / U to the pitch feed-forward (0 = the loop ignores '
              'the wave band; 0.5 takes about half of the wave motion out)', 0.0, 1.0),
    ParamSpec('observer.wave_adaptive', False, 'with the wave model: estimate the wave period '
              '(4-20 s, from the depth the pitch does not explain) and gate the wave model and '
              'the wave feed-forward by the estimated wave amplitude (nothing in calm water)'),
    ParamSpec('observer.wave_gate_amplitude', 0.02, 'adaptive wave model: the gate opens from '
              'this wave amplitude (fully at twice it), m', 1e-4, 10.0),
    ParamSpec('observer.wave_feedforward_min_speed', 0.0, 'adaptive wave model: at or below '
              'this speed no wave feed-forward (the fin cannot follow the wave: it would only '
              'saturate), fully from 1.25x it, m/s (0 = at every speed)', 0.0, 100.0),
    ParamSpec('observer.wave_feedforward_lead', 0.0, 'adaptive wave model: the wave '
              "feed-forward uses the wave rate predicted this far ahead (the pitch loop's lag) "
              'at the estimated period, s', 0.0, 10.0),
    ParamSpec('watchdog.timeout', 0.5, 'state or setpoint older than this is stale, s (at '
              'most 10 s: a longer one is no watchdog)', 0.001, 10.0),
    ParamSpec('failsafe.delta_s', 0.0, 'command sent while data is stale, rad', -1.5, 1.5),
    ParamSpec('failsafe.max_depth', 110.0, 'above this measured depth command a surfacing '
              'pitch whatever the setpoint, m (the depth envelope: setpoint.max_depth <= this '
              '<= state.max_depth)', 0.1, 12000.0),
    ParamSpec('failsafe.surfacing_pitch', 0.2, 'nose-up pitch reference of the depth-envelope '
              'failsafe, rad', 0.0, 1.5),
    ParamSpec('state.min_depth', -5.0, 'a measured depth below this is rejected, m (<= 0: the '
              'surface must be accepted)', -1000.0, 0.0),
    ParamSpec('state.max_depth', 1000.0, 'a measured depth above this is rejected, m (> 0)',
              0.1, 12000.0),
    ParamSpec('state.max_abs_pitch', 1.5, 'a pitch beyond this is rejected, rad', 0.0, math.pi),
    ParamSpec('state.max_age', 0.5, 'timer/event trigger: a state whose stamp is older than '
              'this on arrival (clock of the node) is rejected, s (0 = off)', 0.0, 60.0),
    ParamSpec('state.max_future', 0.5, 'timer/event trigger: a state stamped more than this '
              'ahead of the clock of the node is rejected, s (0 = off)', 0.0, 60.0),
    ParamSpec('state.time_jump', 1.0, "the node's clock more than this behind its reading at "
              'the last accepted state means time went back (restarted simulation, clock '
              'reset): an older stamp is then accepted and the loops re-initialised '
              'bumplessly, s (0 = never: such samples are rejected)', 0.0, 3600.0),
    ParamSpec('state.frozen_timeout', 0.0, 'a measurement that does not change for this long '
              'is treated as stale, s (0 = off)', 0.0, 3600.0),
    ParamSpec('setpoint.timeout', 0.0, 'a setpoint older than this is stale (failsafe), s; '
              '0 = a setpoint holds until replaced (latched, e.g. one message from the '
              'command line)', 0.0, 3600.0),
    ParamSpec('setpoint.min_depth', 0.0, 'setpoints are clamped to at least this, m (>= 0: '
              'never a target above the surface)', 0.0, 12000.0),
    ParamSpec('setpoint.max_depth', 100.0, 'setpoints are clamped to at most this, m',
              0.1, 12000.0),
    # Actuator awareness (auv_depth_control/actuator_monitor.py): fin feedback and the
    # limit-cycle detector, reported in /diagnostics, answered by de-rating the loop.
    ParamSpec('actuator_monitor.enabled', True, 'watch the stern plane (fin feedback when '
              'present, the limit-cycle detector) and de-rate the loop on a finding '
              '(docs/actuator.md)'),
    ParamSpec('actuator_monitor.feedback', True, 'use the measured fin angle '
              '(sensor_msgs/JointState) when it arrives: anti-windup on the real angle and the '
              'fin checks'),
    ParamSpec('actuator_monitor.feedback_topic', 'joint_states', 'topic of the fin feedback',
              read_only=True),
    ParamSpec('actuator_monitor.joint_name', 'stern_plane', 'joint name of the stern plane in '
              'the fin feedback'),
    ParamSpec('actuator_monitor.feedback_timeout', 0.2, 'a fin reading stamped more than this '
              "before the state is not used, s (in lockstep the reading of the state's stamp is "
              'waited for, at least 2 wall s)', 0.001, 10.0),
    ParamSpec('actuator_monitor.time_constant', 0.1, "the stern plane's first-order lag as "
              'configured (what a healthy fin shows), s', 0.0, 10.0),
    ParamSpec('actuator_monitor.tracking_band', 0.05, 'anti-windup window: the command may '
              'lead the measured angle by the configured lag at the rate limit plus this, rad',
              0.0, 1.6),
    ParamSpec('actuator_monitor.gap_band', 0.03, 'a fin further than this behind the '
              'configured fin (predicted over 0.2 s) is behind, rad', 1e-6, 1.6),
    ParamSpec('actuator_monitor.evidence_time', 1.0, 'behind-but-moving samples needed for a '
              'slower or laggier finding, s', 0.02, 1e4),
    ParamSpec('actuator_monitor.stuck_time', 2.0, 'not moving while asked to for this long: '
              'stuck (or more limited), s', 0.02, 1e4),
    ParamSpec('actuator_monitor.tolerance', 0.15, 'a rate or limit below (1 - this) x the '
              'configured one is a finding', 0.0, 0.99),
    ParamSpec('actuator_monitor.lag_tolerance', 0.5, 'an effective lag above (1 + this) x '
              'actuator_monitor.time_constant is a finding', 0.0, 100.0),
    ParamSpec('actuator_monitor.error_ratio', 0.3, 'a rate or limit below this x the '
              'configured one is an ERROR (WARN above)', 0.0, 1.0),
    ParamSpec('actuator_monitor.recover_time', 120.0, 'good evidence needed before one step '
              'of a de-rating is undone, s (doubled by each relapse)', 0.0, INF),
    ParamSpec('actuator_monitor.outer_gain_exponent', 0.75, 'slower fin: outer gains x '
              '(observed / configured rate) ** this', 0.0, 4.0),
    ParamSpec('actuator_monitor.lag_reference_time', 0.1, 'laggier fin: inner gains x (tau_0 '
              '+ this) / (tau + this), s', 0.0, 100.0),
    ParamSpec('actuator_monitor.min_inner_scale', 0.0, 'laggier fin: the inner gains are never '
              'de-rated below this fraction (0 = no floor; 0.5 with the REMUS schedule '
              'inner_pid.schedule.*: lower gains lose its heave-pitch mode, a slow cycle of '
              'metres; docs/schedule.md)', 0.0, 1.0),
    ParamSpec('limit_cycle.enabled', True, "detect a limit cycle on the loop's own signals "
              '(no fin feedback needed) and de-rate on it'),
    ParamSpec('limit_cycle.derate', False, 'answer a detected cycle by de-rating (rate limit '
              'and outer gains x limit_cycle.step per finding); false = report only (on the '
              'REMUS an established cycle outlives every de-rating tried: docs/actuator.md)'),
    ParamSpec('limit_cycle.min_amplitude', 0.05, 'depth-error amplitude counted (crossings '
              'of +- this), m', 1e-6, INF),
    ParamSpec('limit_cycle.min_period', 3.0, 'shortest period of a limit cycle, s', 0.02, INF),
    ParamSpec('limit_cycle.max_period', 200.0, 'longest period of a limit cycle, s', 0.02,
              INF),
    ParamSpec('limit_cycle.cycles', 3, 'full cycles of a sustained oscillation before a '
              'finding', 1, 100),
    ParamSpec('limit_cycle.saturation_fraction', 0.05, 'fraction of the cycles the command '
              'must spend at its rate or amplitude limit', 0.0, 1.0),
    ParamSpec('limit_cycle.step', 0.7, 'each finding: delta_rate_limit and the outer gains x '
              'this', 0.05, 0.99),
    ParamSpec('limit_cycle.max_level', 4, 'de-rating steps before a cycle that persists is an '
              'ERROR', 1, 20),
    ParamSpec('limit_cycle.recover_time', 600.0, 'without a cycle for this long one step is '
              'undone, s (doubled by each relapse)', 0.0, INF),
)


# Settings of the node itself (how it runs), beside the control law's parameters.
NODE_PARAMS = CONTROLLER_PARAMS + (
    ParamSpec('trigger', 'timer', 'timer (rate_hz) | event (a step on each state, latest '
              'setpoint: lowest latency) | state (lockstep: a step per state once the setpoint '
              'of its stamp is in)', choices=('timer', 'event', 'state'), read_only=True),
    ParamSpec('diagnostics_period', 0.5, 'period of /diagnostics, s', 0.01, 60.0,
              read_only=True),
    ParamSpec('diagnostics.hardware_id', 'none', 'hardware_id of the /diagnostics status: '
              'what tells vehicles apart (diagnostic_updater warns while it is unset)',
              read_only=True),
    ParamSpec('frame_id', 'base_link_frd', 'header.frame_id of delta_s_cmd and '
              'controller_state: the body frame (FRD, marine convention)', read_only=True),
    # Lifecycle (managed node): unconfigured -> inactive (neutral command) -> active (armed).
    ParamSpec('autostart', True, 'configure and activate (arm) at start, as the nav2 '
              "lifecycle manager's autostart; false: start unconfigured and wait for "
              '`ros2 lifecycle set` (a vehicle armed by its mission manager)', read_only=True),
    ParamSpec('first_input_timeout', 10.0, 'armed, waiting for the first state and setpoint '
              'is WARN (failsafe command) for this long after activation, then ERROR, s '
              '(0 = WARN for ever)', 0.0, INF, read_only=True),
    # h20 (issue 20): per-step work only where it must be.
    ParamSpec('controller_state_decimation', 1, 'publish controller_state every N-th control '
              'step (1 = every step)', 1, 10000, read_only=True),
)


@dataclass(frozen=True)
class NodeSettings:
    """Controller-node settings that are not part of the control law."""

    rate_hz: float
    watchdog_timeout: float
    failsafe_delta_s: float
    failsafe_max_depth: float
    surfacing_pitch: float
    state_min_depth: float
    state_max_depth: float
    state_max_abs_pitch: float
    frozen_timeout: float
    setpoint_min_depth: float
    setpoint_max_depth: float
    state_max_age: float = 0.0
    state_max_future: float = 0.0
    state_time_jump: float = 0.0
    setpoint_timeout: float = 0.0


def _pid(p, loop):
    return PidGains(kp=p[f'{loop}.kp'], ki=p[f'{loop}.ki'], kd=p[f'{loop}.kd'],
                    derivative_filter=p[f'{loop}.derivative_filter'],
                    anti_windup=p[f'{loop}.anti_windup'],
                    tracking_time=p[f'{loop}.tracking_time'], name=loop,
                    derivative_on=p[f'{loop}.derivative_on'])


def _schedule(p):
    if not p['inner_pid.schedule.enabled']:
        return GainSchedule()
    return GainSchedule(speeds=p['inner_pid.schedule.speeds'], kp=p['inner_pid.schedule.kp'],
                        ki=p['inner_pid.schedule.ki'], kd=p['inner_pid.schedule.kd'])


def _reference(p):
    r = {k: v for k, v in _group(p, 'reference.').items() if not k.startswith('hold_pitch.')}
    if p['reference.hold_pitch.enabled']:
        r.update(hold_speeds=p['reference.hold_pitch.speeds'],
                 hold_pitch=p['reference.hold_pitch.pitch'])
    return ReferenceConfig(**r)


def _group(p, prefix):
    return {k[len(prefix):]: v for k, v in p.items() if k.startswith(prefix)}


_FIELD_PARAM = {'e_gain': 'fuzzy.e_gain', 'de_gain': 'fuzzy.de_gain', 'u_gain': 'fuzzy.u_gain',
                'de_filter': 'fuzzy.de_filter', 'fuzzy_integral_gain': 'fuzzy.integral_gain',
                'fuzzy_integral_limit': 'fuzzy.integral_limit',
                'feedforward_speed': 'feedforward.speed', 'rules': 'fuzzy.rules',
                'default_output': 'fuzzy.default_output', 'lead_max_hf_gain': 'lead.max_hf_gain',
                'feedforward_lead_time': 'feedforward.lead_time',
                'pitch_guard_time': 'pitch_guard.time', 'pitch_guard_gain': 'pitch_guard.gain',
                'pitch_guard_brake': 'pitch_guard.brake'}


def controller_from_params(p):
    """(DualLoopConfig, NodeSettings) from a complete flat dict; ConfigError on any problem."""
    fuzzy = {var: {'universe': p[f'fuzzy.{var}.universe'], 'labels': p[f'fuzzy.{var}.labels'],
                   'types': p[f'fuzzy.{var}.types'], 'points': p[f'fuzzy.{var}.points']}
             for var in ('e', 'de', 'u')}
    fuzzy['rules'] = p['fuzzy.rules']
    try:
        cfg = DualLoopConfig(
            mode=p['mode'], fuzzy=fuzzy, e_gain=p['fuzzy.e_gain'], de_gain=p['fuzzy.de_gain'],
            u_gain=p['fuzzy.u_gain'], de_filter=p['fuzzy.de_filter'],
            fuzzy_integral_gain=p['fuzzy.integral_gain'],
            fuzzy_integral_limit=p['fuzzy.integral_limit'],
            lead=LeadConfig(p['lead.gain'], p['lead.time_constant'], p['lead.alpha']),
            outer_pid=_pid(p, 'outer_pid'), inner_pid=_pid(p, 'inner_pid'),
            feedforward=p['feedforward.enabled'], feedforward_speed=p['feedforward.speed'],
            pitch_limit=p['pitch_limit'], delta_limit=p['delta_limit'],
            delta_rate_limit=p['delta_rate_limit'], bumpless_time=p['bumpless_time'],
            default_output=p['fuzzy.default_output'],
            lead_max_hf_gain=p['lead.max_hf_gain'],
            feedforward_lead_time=p['feedforward.lead_time'],
            heave_feedforward=p['heave_feedforward'], speed_scheduling=p['speed_scheduling'],
            min_speed=p['min_speed'], integral_band=p['integral_band'],
            inner_schedule=_schedule(p),
            pitch_guard_time=p['pitch_guard.time'], pitch_guard_gain=p['pitch_guard.gain'],
            pitch_guard_brake=p['pitch_guard.brake'],
            reference=_reference(p),
            observer=ObserverConfig(**_group(p, 'observer.')))
    except ConfigError as e:
        name, _, reason = str(e).partition(':')
        if name in _FIELD_PARAM:
            raise ConfigError(f'{_FIELD_PARAM[name]}:{reason}') from None
        if name.split('.')[0] in ('e', 'de', 'u'):
            raise ConfigError(f'fuzzy.{e}') from None
        raise
    s = NodeSettings(
        rate_hz=p['rate_hz'], watchdog_timeout=p['watchdog.timeout'],
        failsafe_delta_s=p['failsafe.delta_s'], failsafe_max_depth=p['failsafe.max_depth'],
        surfacing_pitch=p['failsafe.surfacing_pitch'], state_min_depth=p['state.min_depth'],
        state_max_depth=p['state.max_depth'], state_max_abs_pitch=p['state.max_abs_pitch'],
        frozen_timeout=p['state.frozen_timeout'], setpoint_min_depth=p['setpoint.min_depth'],
        setpoint_max_depth=p['setpoint.max_depth'], state_max_age=p['state.max_age'],
        state_max_future=p['state.max_future'], state_time_jump=p['state.time_jump'],
        setpoint_timeout=p['setpoint.timeout'])
    if 0.0 < cfg.delta_rate_limit < MIN_RATE_LIMIT:
        raise ConfigError(f'delta_rate_limit: {cfg.delta_rate_limit} rad/s freezes the command: '
                          f'0 (off) or at least {MIN_RATE_LIMIT} rad/s')
    u_lo, u_hi = p['fuzzy.u.universe'][0], p['fuzzy.u.universe'][-1]
    if not u_lo <= cfg.default_output <= u_hi:
        raise ConfigError(f'fuzzy.default_output: {cfg.default_output} is outside the u '
                          f'universe [{u_lo}, {u_hi}]')
    if abs(s.failsafe_delta_s) > cfg.delta_limit:
        raise ConfigError(f'failsafe.delta_s: |{s.failsafe_delta_s}| exceeds delta_limit '
                          f'{cfg.delta_limit}')
    if s.state_max_depth <= s.state_min_depth:
        raise ConfigError('state.max_depth: must be > state.min_depth')
    if s.setpoint_max_depth <= s.setpoint_min_depth:
        raise ConfigError('setpoint.max_depth: must be > setpoint.min_depth')
    # One depth envelope (issue 17): the setpoints lie inside the failsafe depth, which lies
    # inside the plausible states: state.min_depth <= setpoint.min_depth < setpoint.max_depth
    # <= failsafe.max_depth <= state.max_depth.
    if s.setpoint_min_depth < s.state_min_depth:
        raise ConfigError(f'setpoint.min_depth: {s.setpoint_min_depth} m is below '
                          f'state.min_depth {s.state_min_depth} m (a setpoint the state '
                          'checks would refuse to reach)')
    if s.failsafe_max_depth < s.setpoint_max_depth:
        raise ConfigError(f'failsafe.max_depth: {s.failsafe_max_depth} m is shallower than '
                          f'setpoint.max_depth {s.setpoint_max_depth} m (a setpoint inside '
                          'the failsafe zone)')
    if s.failsafe_max_depth > s.state_max_depth:
        raise ConfigError(f'failsafe.max_depth: {s.failsafe_max_depth} m is beyond '
                          f'state.max_depth {s.state_max_depth} m (the failsafe could never '
                          'see it)')
    monitor_from_params(p)   # checked with the rest (the node builds it from the same values)
    return cfg, s


def monitor_from_params(p):
    """The actuator monitor's ``MonitorConfig`` from a flat dict of the controller's values
    (``actuator_monitor.*``, ``limit_cycle.*``); ConfigError naming the parameter."""
    from auv_depth_control.actuator_monitor import MonitorConfig
    keys = {'actuator_monitor.': '', 'limit_cycle.': 'lc_'}
    kw = {}
    for prefix, field in keys.items():
        for name, v in _group(p, prefix).items():
            if name not in ('feedback_topic', 'joint_name', 'feedback_timeout'):
                kw[field + name] = v
    return MonitorConfig(**kw)


def default_controller_config(**overrides):
    """The schema defaults (= config/autopilot.yaml) as a DualLoopConfig, with overrides given
    by parameter name, e.g. ``default_controller_config(mode='pid')``."""
    p = defaults(CONTROLLER_PARAMS)
    for k, v in overrides.items():
        p[k.replace('__', '.')] = v
    return controller_from_params(p)[0]


def paper_controller_config(**overrides):
    """The paper's configuration (config/paper.yaml) as a DualLoopConfig, with overrides given
    by parameter name as in ``default_controller_config``."""
    from auv_depth_control.parameters.files import find_config
    from auv_depth_control.parameters.schema import load_yaml_params
    p = load_yaml_params([find_config('paper.yaml')], 'depth_controller', CONTROLLER_PARAMS)
    for k, v in overrides.items():
        p[k.replace('__', '.')] = v
    return controller_from_params(p)[0]
