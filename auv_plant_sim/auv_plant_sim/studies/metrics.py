"""Response metrics on sampled signals (numpy arrays of equal length, t increasing).

Conventions that the metrics share:
- "Settled" (``settling``, ``step_metrics``, ``disturbance_metrics``): inside the band from some
  sample until the end of the run, and for at least ``min_hold`` seconds before the end;
  otherwise the time is NaN ("not settled"). A limit cycle whose last sample happens to fall
  inside the band is therefore not settled.
- Commands are sampled and held (zero-order hold): command k applies over [t_k, t_k+1), and
  the first command is reached from ``delta0`` (the actuator's initial value) in one period,
  so the first command's jump counts as actuator motion.
"""

import math

import numpy as np

__all__ = ['DEFAULT_MIN_HOLD', 'DEFAULT_LIMIT_CYCLE_WINDOW', 'DEFAULT_DEPTH_P2P_MAX',
           'step_metrics', 'settling', 'error_integrals', 'actuator_metrics',
           'actuator_activity', 'limit_cycle_metrics', 'sinusoid_metrics',
           'disturbance_metrics']

DEFAULT_MIN_HOLD = 5.0              # s inside the band, up to the end of the run, to be settled
DEFAULT_LIMIT_CYCLE_WINDOW = 60.0   # s, the last part of the run the limit-cycle check looks at
DEFAULT_DEPTH_P2P_MAX = 0.03        # m, depth peak-to-peak above which the run is not steady
SATURATION_TOL = 1e-9               # rad: |delta| within this of the limit counts as saturated
_TIME_EPS = 1e-9                    # s: durations this close count as equal (k * dt rounding)
_AMPLITUDE_EPS = 1e-9               # a fitted amplitude below this share of max |ref| is none


def _trapz(y, t):
    return float(np.trapezoid(y, t)) if len(t) > 1 else 0.0


def error_integrals(t, e, t0=None):
    """IAE, ISE and ITAE of the error e(t) from t0 (default: first sample)."""
    t, e = np.asarray(t, float), np.asarray(e, float)
    t0 = t[0] if t0 is None else t0
    m = t >= t0
    tt, ee = t[m], e[m]
    return {'iae': _trapz(np.abs(ee), tt), 'ise': _trapz(ee * ee, tt),
            'itae': _trapz((tt - t0) * np.abs(ee), tt)}


def _in_band_to_end(tt, outside, min_hold):
    """(time, hold) for times tt measured from the origin and the outside-band mask: time is
    the first sample after the last one outside (0.0 if none is outside), hold how long the
    signal then stays inside until the end; time is NaN unless hold >= min_hold."""
    if outside[-1]:
        return math.nan, 0.0
    last = np.nonzero(outside)[0]
    time = 0.0 if len(last) == 0 else float(tt[last[-1] + 1])
    hold = float(tt[-1]) - time
    return (time if hold >= min_hold - _TIME_EPS else math.nan), hold


def settling(t, y, y0, y_final, t_step=0.0, band=0.02, min_hold=DEFAULT_MIN_HOLD):
    """Settling of a step y0 -> y_final at t_step: 'settling_time' (s from t_step) is the first
    sample from which |y - y_final| <= band |y_final - y0| holds until the end of the run, NaN
    unless it then holds for at least ``min_hold`` s; 'settled' says whether it is finite;
    'hold_time' is how long the response stays in the band at the end (0 if the last sample is
    outside)."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    size = y_final - y0
    if size == 0.0:
        raise ValueError('step_metrics: zero step size')
    m = t >= t_step
    frac = (y[m] - y0) / size
    time, hold = _in_band_to_end(t[m] - t_step, np.abs(frac - 1.0) > band, min_hold)
    return {'settling_time': time, 'settled': not math.isnan(time), 'hold_time': hold}


def step_metrics(t, y, y0, y_final, t_step=0.0, band=0.02, min_hold=DEFAULT_MIN_HOLD):
    """Rise time (10-90 %), settling time (band of the step size, see ``settling``: NaN when not
    settled), overshoot (% of the step), steady-state error (mean of the last 5 % of the run),
    from a step y0 -> y_final at t_step. Times are measured from t_step; NaN where the response
    never gets there."""
    s = settling(t, y, y0, y_final, t_step, band, min_hold)
    t, y = np.asarray(t, float), np.asarray(y, float)
    m = t >= t_step
    t, y = t[m] - t_step, y[m]
    frac = (y - y0) / (y_final - y0)          # 0 -> 1 whatever the direction of the step
    t90 = _cross(t, frac, 0.9)
    rise = math.nan if t90 is None else float(t90 - _cross(t, frac, 0.1))
    overshoot = max(0.0, float(np.max(frac) - 1.0) * 100.0)
    tail = max(1, len(y) // 20)
    sse = float(y_final - np.mean(y[-tail:]))
    return {'rise_time': rise, 'settling_time': s['settling_time'], 'overshoot_pct': overshoot,
            'steady_state_error': sse}


def _cross(t, f, level):
    """The time where f first reaches level, interpolated linearly between the samples around
    it (the first sample's time if f starts there); None if f never does."""
    reached = f >= level
    if not np.any(reached):
        return None
    i = int(np.argmax(reached))
    if i == 0:
        return t[0]
    f0, f1 = f[i - 1], f[i]
    return t[i - 1] + (level - f0) / (f1 - f0) * (t[i] - t[i - 1])


def _command_steps(t, delta, delta0):
    """The jumps into each command (the first from delta0; none when delta0 is None), the
    period each jump takes (the first one the first period) and the time each command is held
    (the last one the last period)."""
    t, delta = np.asarray(t, float), np.asarray(delta, float)
    if len(t) < 2:
        raise ValueError('actuator metrics: need at least two samples')
    h = np.diff(t)
    jumps = np.diff(delta, prepend=delta[0] if delta0 is None else delta0)
    return delta, jumps, np.concatenate(([h[0]], h)), np.concatenate((h, [h[-1]]))


def actuator_metrics(t, delta, delta0=0.0):
    """Peak |delta_s| and peak |rate| of the commands, the first command's jump from delta0
    (the actuator's initial value) over one period included (left out when delta0 is None)."""
    delta, jumps, h_in, _ = _command_steps(t, delta, delta0)
    return {'max_abs_delta_s': float(np.max(np.abs(delta))),
            'max_abs_delta_s_rate': float(np.max(np.abs(jumps) / h_in))}


def actuator_activity(t, delta, delta_limit=None, delta0=0.0, window=None):
    """How hard the actuator works, the first command's jump from delta0 included:
    'delta_s_rate_rms' (rad/s, time-weighted RMS of the command rate), 'delta_s_tv_per_s'
    (total variation per second, rad/s), 'max_abs_delta_s_rate' (rad/s) and
    'saturated_fraction' (share of the time |delta_s| is at ``delta_limit``, within
    SATURATION_TOL; NaN without a limit). The time base is the run plus the first period;
    with ``window`` (s), only the commands from t_end - window on (and the jumps into them)
    count. Raises ValueError on a run shorter than the window."""
    delta, jumps, h_in, h_hold = _command_steps(t, delta, delta0)
    if window is not None:
        m = _last_window(t, window, 'actuator_activity')
        delta, jumps, h_in, h_hold = delta[m], jumps[m], h_in[m], h_hold[m]
    rate = jumps / h_in
    span = float(np.sum(h_in))
    if delta_limit is None:
        saturated = math.nan
    else:
        at_limit = np.abs(delta) >= delta_limit - SATURATION_TOL
        saturated = float(np.sum(h_hold[at_limit]) / np.sum(h_hold))
    return {'delta_s_rate_rms': math.sqrt(float(np.sum(rate * rate * h_in)) / span),
            'delta_s_tv_per_s': float(np.sum(np.abs(jumps))) / span,
            'max_abs_delta_s_rate': float(np.max(np.abs(rate))),
            'saturated_fraction': saturated}


def _last_window(t, window, who):
    """The mask of the samples in the last ``window`` s of the run (t_end - window included)."""
    t = np.asarray(t, float)
    if t[-1] - t[0] < window - _TIME_EPS:
        raise ValueError(f'{who}: run of {t[-1] - t[0]} s is shorter than the window of '
                         f'{window} s')
    return t >= t[-1] - window - _TIME_EPS


def limit_cycle_metrics(t, depth, delta_s, window=DEFAULT_LIMIT_CYCLE_WINDOW,
                        depth_p2p_max=DEFAULT_DEPTH_P2P_MAX, delta_s_p2p_max=None,
                        depth_true=None):
    """Peak-to-peak of depth ('depth_p2p', of ``depth_true`` when given) and of delta_s
    ('delta_s_p2p') over the last ``window`` s of the run, and the verdict 'limit_cycle': True
    when depth_p2p > depth_p2p_max, or delta_s_p2p > delta_s_p2p_max when that is given. It
    flags any motion above the thresholds in the window, an oscillation or a drift: a run must
    be long enough for its transient to be over. Raises ValueError on a run shorter than the
    window."""
    delta_s = np.asarray(delta_s, float)
    z = np.asarray(depth if depth_true is None else depth_true, float)
    m = _last_window(t, window, 'limit_cycle_metrics')
    depth_p2p, delta_p2p = float(np.ptp(z[m])), float(np.ptp(delta_s[m]))
    cycle = depth_p2p > depth_p2p_max or (delta_s_p2p_max is not None
                                          and delta_p2p > delta_s_p2p_max)
    return {'depth_p2p': depth_p2p, 'delta_s_p2p': delta_p2p, 'limit_cycle': bool(cycle)}


def _fundamental(t, y, w):
    a = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
    (s, c, off), *_ = np.linalg.lstsq(a, y, rcond=None)
    return math.hypot(s, c), math.atan2(c, s), off


def sinusoid_metrics(t, ref, y, period, t_start=None):
    """RMS tracking error, and the response's fundamental against the reference's: amplitude
    ratio (NaN when the reference has no fundamental) and phase lag (rad in [-pi, pi) and s;
    positive when the response lags), from t_start (default one period after the first sample,
    to skip the transient)."""
    t, ref, y = (np.asarray(v, float) for v in (t, ref, y))
    t_start = t[0] + period if t_start is None else t_start
    m = t >= t_start
    t, ref, y = t[m], ref[m], y[m]
    w = 2.0 * math.pi / period
    ar, pr, _ = _fundamental(t, ref, w)
    ay, py, _ = _fundamental(t, y, w)
    lag = (pr - py + math.pi) % (2.0 * math.pi) - math.pi
    has_fundamental = ar > _AMPLITUDE_EPS * np.max(np.abs(ref))
    return {'rms_error': float(np.sqrt(np.mean((ref - y) ** 2))),
            'amplitude_ratio': ay / ar if has_fundamental else math.nan,
            'phase_lag_rad': lag, 'phase_lag_s': lag / w}


def disturbance_metrics(t, ref, y, t_dist, band, min_hold=DEFAULT_MIN_HOLD):
    """Peak |ref - y| from t_dist on, and the recovery time: from t_dist to the first sample
    from which |ref - y| <= band holds until the end of the run, for at least ``min_hold`` s
    (NaN otherwise; 0.0 when the error never leaves the band)."""
    t, ref, y = (np.asarray(v, float) for v in (t, ref, y))
    m = t >= t_dist
    t, e = t[m], np.abs(ref[m] - y[m])
    rec, _ = _in_band_to_end(t - t_dist, e > band, min_hold)
    return {'disturbance_peak': float(np.max(e)), 'recovery_time': rec}
