"""Which controller parameters act in a given configuration, and why the others do not.

``parameter_activity(values)`` classifies every parameter of ``CONTROLLER_PARAMS`` for a
complete set of values (a configuration):

- ``active``: changing it changes the control law's output in this configuration;
- ``inactive``: it does nothing here (the reason says what would make it act); the node warns
  about these at start and on every accepted change, so an accepted parameter never silently
  does nothing;
- ``conditional``: part of the law but acting only on an event (a reconfiguration, a mode
  switch, the failsafe's override) or in part of the envelope (a speed range, a saturation);
- ``name``: a label (names only; a rename that breaks the rule table is refused);
- ``check``: a bound checked when the configuration is built (it refuses, it does not act);
- ``supervision``: the node's supervision around the law (stale data, envelope, rejected
  samples), acting on those events (tested in test_watchdog, test_safety, test_reliability).

``test/test_parameter_activity.py`` perturbs every parameter and checks this classification
against what a closed-loop run does; ``tools/parameter_activity.py`` writes the table of
docs/parameters_activity.md from it.
"""

import math

__all__ = ['CATEGORIES', 'inactive_parameters', 'parameter_activity']

CATEGORIES = ('active', 'inactive', 'conditional', 'name', 'check', 'supervision')

_SUPERVISION = ('watchdog.', 'failsafe.', 'state.', 'setpoint.', 'actuator_monitor.',
                'limit_cycle.')


def _fuzzy_var_names(var):
    return [f'fuzzy.{var}.{k}' for k in ('universe', 'labels', 'types', 'points')]


def parameter_activity(p):
    """{name: (category, reason)} for every controller parameter, from the values ``p``."""
    mode = p['mode']
    pid = mode == 'pid'
    obs = p['observer.enabled']
    ref = p['reference.enabled']
    sched = p['speed_scheduling']
    ff = p['feedforward.enabled']
    table = sched and p['inner_pid.schedule.enabled']
    out = {}

    def put(names, category, reason=''):
        for n in names if isinstance(names, (list, tuple)) else [names]:
            out[n] = (category, reason)

    put(['mode', 'rate_hz', 'pitch_limit', 'delta_limit', 'delta_rate_limit'], 'active')
    put('bumpless_time', 'conditional', 'decay of the offset after a mode switch, a '
        'reconfiguration or the failsafe override')
    # -- fuzzy outer loop
    fuzzy = ['fuzzy.e_gain', 'fuzzy.de_gain', 'fuzzy.u_gain', 'fuzzy.de_filter',
             'fuzzy.rules', 'fuzzy.integral_gain', 'fuzzy.integral_limit',
             'fuzzy.default_output'] + sum((_fuzzy_var_names(v) for v in ('e', 'de', 'u')), [])
    if pid:
        put(fuzzy, 'inactive', 'mode pid (the fuzzy outer loop is not used)')
    else:
        put(fuzzy, 'active')
        if p['fuzzy.integral_gain'] <= 0.0:
            put('fuzzy.integral_limit', 'inactive', 'fuzzy.integral_gain is 0')
        else:
            put('fuzzy.integral_limit', 'conditional', 'acts when the integral reaches it')
        put('fuzzy.default_output', 'inactive', 'the e and de sets cover their universes '
            '(validated), so some rule always fires')
        put('fuzzy.u.universe', 'check', "bounds the output sets' points (the output is "
            'their centroid, never clipped)')
        put(['fuzzy.e.labels', 'fuzzy.de.labels', 'fuzzy.u.labels'], 'name',
            'names (the rules refer to the u labels; e and de sets are by position)')
        for var in ('e', 'de'):
            t = p[f'fuzzy.{var}.types']
            if t[0] == 'left_shoulder' and t[-1] == 'right_shoulder':
                put(f'fuzzy.{var}.universe', 'check', 'with shoulder sets at both ends, '
                    'clipping the input to the universe changes no membership: it only bounds '
                    'the points')
    # -- lead
    lead = ['lead.gain', 'lead.time_constant', 'lead.alpha']
    if mode == 'fuzzy_lead':
        put(lead, 'active')
    else:
        put(lead, 'inactive', f'mode {mode} (no lead)')
    put('lead.max_hf_gain', 'check', 'refuses a lead whose |K| / alpha exceeds it')
    # -- outer PID
    outer = [f'outer_pid.{k}' for k in ('kp', 'ki', 'kd', 'derivative_filter', 'anti_windup',
                                        'tracking_time', 'derivative_on')
             if f'outer_pid.{k}' in p]
    if not pid:
        put(outer, 'inactive', f'mode {mode} (the outer PID is not used)')
    else:
        _pid_activity(p, 'outer_pid', put)
    # -- inner PID and its schedule
    _pid_activity(p, 'inner_pid', put, scheduled=table)
    sch = [f'inner_pid.schedule.{k}' for k in ('speeds', 'kp', 'ki', 'kd')]
    one = len(p['inner_pid.schedule.speeds']) == 1 and all(
        p[f'inner_pid.schedule.{k}'] == [p[f'inner_pid.{k}']] for k in ('kp', 'ki', 'kd'))
    if table:
        put(['inner_pid.schedule.enabled'] + sch, 'active')
        if one:
            put('inner_pid.schedule.enabled', 'inactive', 'the table is one point with the '
                'inner_pid gains: it changes nothing')
        put(['inner_pid.kp', 'inner_pid.ki', 'inner_pid.kd'], 'inactive',
            'the inner schedule replaces them (inner_pid.schedule.enabled, speed_scheduling)')
    elif not sched:
        put(['inner_pid.schedule.enabled'] + sch, 'inactive', 'speed_scheduling is off')
    else:
        put('inner_pid.schedule.enabled', 'inactive' if one else 'active',
            'the table is one point with the inner_pid gains: it changes nothing' if one
            else '')
        put(sch, 'inactive', 'inner_pid.schedule.enabled is false')
    # -- feed-forward, scheduling, integral band
    put('feedforward.enabled', 'active')
    if ff or obs or sched:
        put('feedforward.speed', 'active')
    else:
        put('feedforward.speed', 'inactive', 'no feed-forward, observer or speed scheduling')
    if ff and ref:
        put('feedforward.lead_time', 'active')
    else:
        put('feedforward.lead_time', 'inactive', 'needs feedforward.enabled and '
            'reference.enabled')
    put('heave_feedforward', 'active' if obs else 'check',
        '' if obs else 'refused when true without the observer')
    put('speed_scheduling', 'active')
    if sched:
        put('min_speed', 'conditional', 'acts while the measured speed is below it')
    else:
        put('min_speed', 'inactive', 'speed_scheduling is off')
    has_i = (pid and p['outer_pid.ki'] > 0.0) or (not pid and p['fuzzy.integral_gain'] > 0.0)
    if has_i:
        put('integral_band', 'active')
    else:
        put('integral_band', 'inactive', 'no outer integral (outer_pid.ki or '
            'fuzzy.integral_gain is 0)')
    # -- reference model
    rnames = [f'reference.{k}' for k in ('bandwidth', 'max_rate', 'max_accel', 'speed_margin')]
    put('reference.enabled', 'active')
    if ref:
        put(rnames, 'active')
        if not sched:
            put('reference.speed_margin', 'inactive', 'speed_scheduling is off (no speed)')
        elif p['reference.speed_margin'] > 0.0:
            u = p['reference.max_rate'] / (p['reference.speed_margin']
                                           * math.sin(p['pitch_limit']))
            put('reference.max_rate', 'conditional', f'the rate limit is min(max_rate, '
                f'speed_margin U sin(pitch_limit)): max_rate binds above U = {u:.3g} m/s')
    else:
        put(rnames, 'inactive', 'reference.enabled is false')
    _envelope_activity(p, put, ref, sched)
    # -- observer
    onames = [f'observer.{k}' for k in (
        'depth_noise', 'pitch_noise', 'pitch_rate_noise', 'depth_rate_noise', 'use_depth_rate',
        'depth_process_noise', 'heave_process_noise', 'heave_initial_std')]
    onames += [k for k in p if k.startswith(('observer.wave', 'observer.depth_noise_'))]
    put('observer.enabled', 'active')
    if obs:
        put(onames, 'active')
        if not p['observer.use_depth_rate']:
            put('observer.depth_rate_noise', 'inactive', 'observer.use_depth_rate is false')
        _noise_schedule_activity(p, put, sched)
        _wave_activity(p, put)
    else:
        put(onames, 'inactive', 'observer.enabled is false')
    for k in p:
        if k.startswith(_SUPERVISION):
            put(k, 'supervision', "the node's checks around the law (stale or out-of-range "
                'data, depth envelope, the actuator monitor)')
    return out


def _pid_activity(p, loop, put, scheduled=False):
    kp, ki, kd = (p[f'{loop}.{k}'] for k in ('kp', 'ki', 'kd'))
    if scheduled:
        ki = max(p['inner_pid.schedule.ki'])
        kd = max(p['inner_pid.schedule.kd'])
    put([f'{loop}.kp', f'{loop}.ki', f'{loop}.kd'], 'active')
    if kd > 0.0:
        put(f'{loop}.derivative_filter', 'active')
    else:
        put(f'{loop}.derivative_filter', 'inactive', f'{loop}.kd is 0')
    if f'{loop}.derivative_on' in p:
        if kd <= 0.0:
            put(f'{loop}.derivative_on', 'inactive', f'{loop}.kd is 0')
        elif loop == 'outer_pid' and p['observer.enabled']:
            put(f'{loop}.derivative_on', 'inactive', "the observer's error rate is the "
                'derivative input')
        else:
            put(f'{loop}.derivative_on', 'active')
    band = loop == 'outer_pid' and p['integral_band'] > 0.0
    if ki > 0.0 and band:
        put([f'{loop}.anti_windup', f'{loop}.tracking_time'], 'conditional', 'only while the '
            f'pitch reference saturates within integral_band ({p["integral_band"]} m) of '
            'the target (the integral is held outside it)')
        if p[f'{loop}.anti_windup'] != 'back_calculation':
            put(f'{loop}.tracking_time', 'inactive', f'{loop}.anti_windup is not '
                'back_calculation')
    elif ki > 0.0:
        put(f'{loop}.anti_windup', 'active')
        if p[f'{loop}.anti_windup'] == 'back_calculation':
            put(f'{loop}.tracking_time', 'active')
        else:
            put(f'{loop}.tracking_time', 'inactive', f'{loop}.anti_windup is not '
                'back_calculation')
    else:
        put(f'{loop}.anti_windup', 'inactive', f'{loop}.ki is 0 (no integral to wind up)')
        put(f'{loop}.tracking_time', 'conditional', f'{loop}.ki is 0: only the decay of a '
            'bumpless offset after a reconfiguration')


def _envelope_activity(p, put, ref, sched):
    """The pitch envelope (pitch_guard.*) and the holdable-pitch table (reference.hold_pitch.*),
    when the schema has them (h17d)."""
    if 'pitch_guard.time' in p:
        put('pitch_guard.time', 'conditional', 'acts while the pitch predicted pitch_guard.time '
            'ahead passes pitch_limit')
        if p['pitch_guard.time'] > 0.0:
            put('pitch_guard.gain', 'conditional', 'acts while the pitch predicted '
                'pitch_guard.time ahead passes pitch_limit')
        else:
            put('pitch_guard.gain', 'inactive', 'pitch_guard.time is 0 (no pitch envelope)')
        if 'pitch_guard.brake' in p:
            if p['pitch_guard.time'] <= 0.0:
                put('pitch_guard.brake', 'inactive', 'pitch_guard.time is 0 (no pitch envelope)')
            elif p['delta_rate_limit'] <= 0.0:
                put('pitch_guard.brake', 'inactive', 'delta_rate_limit is 0 (no fin rate to '
                    'brake at)')
            else:
                put('pitch_guard.brake', 'conditional', 'acts while the fin pushes the pitch '
                    'toward pitch_limit and the predicted pitch passes it')
    if 'reference.hold_pitch.enabled' not in p:
        return
    names = ['reference.hold_pitch.enabled', 'reference.hold_pitch.speeds',
             'reference.hold_pitch.pitch']
    if not ref:
        put(names, 'inactive', 'reference.enabled is false')
    elif not sched or p['reference.speed_margin'] <= 0.0:
        put(names, 'inactive', 'the rate limit does not depend on speed (speed_scheduling off '
            'or reference.speed_margin 0)')
    elif not p['reference.hold_pitch.enabled']:
        put(names[0], 'conditional', 'acts where the holdable pitch at U is below pitch_limit')
        put(names[1:], 'inactive', 'reference.hold_pitch.enabled is false')
    else:
        put(names, 'conditional', 'acts where the holdable pitch at U is below pitch_limit '
            '(on the REMUS 100 below about 0.65 m/s)')


def _noise_schedule_activity(p, put, sched):
    """The observer's depth noise over speed (observer.depth_noise_speed / _exponent)."""
    if 'observer.depth_noise_speed' not in p:
        return
    names = ['observer.depth_noise_speed', 'observer.depth_noise_exponent']
    un = p['observer.depth_noise_speed']
    if un <= 0.0:
        put('observer.depth_noise_exponent', 'inactive', 'observer.depth_noise_speed is 0')
    elif not sched:
        ok = un > p['feedforward.speed']
        put(names, 'conditional' if ok else 'inactive', 'speed_scheduling is off: the filter '
            f"runs at feedforward.speed, {'below' if ok else 'at or above'} "
            'depth_noise_speed')
    else:
        put(names, 'conditional', f'acts below U = {un:g} m/s')


def _wave_activity(p, put):
    """The observer's wave model (observer.wave_*), when the schema has it."""
    if 'observer.wave_enabled' not in p:
        return
    names = [k for k in p if k.startswith('observer.wave') and k != 'observer.wave_enabled']
    if not p['observer.wave_enabled']:
        put(names, 'inactive', 'observer.wave_enabled is false')
        return
    adaptive = [k for k in ('observer.wave_gate_amplitude', 'observer.wave_feedforward_min_speed',
                            'observer.wave_feedforward_lead') if k in p]
    if not p.get('observer.wave_adaptive', False):
        put(adaptive, 'inactive', 'observer.wave_adaptive is false')
    elif p.get('observer.wave_feedforward', 0.0) <= 0.0:
        put(adaptive[1:], 'inactive', 'observer.wave_feedforward is 0')


def inactive_parameters(p):
    """{name: reason} of the parameters that do nothing in the configuration ``p``."""
    return {k: r for k, (c, r) in parameter_activity(p).items() if c == 'inactive'}
