"""Response metrics on sampled signals (numpy arrays of equal length, t increasing)."""

import math

import numpy as np

__all__ = ['step_metrics', 'error_integrals', 'actuator_metrics', 'sinusoid_metrics',
           'disturbance_metrics']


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


def step_metrics(t, y, y0, y_final, t_step=0.0, band=0.02):
    """Rise time (10-90 %), settling time (band of the step size), overshoot (% of the step),
    steady-state error (mean of the last 5 % of the run), from a step y0 -> y_final at t_step.
    Times are measured from t_step; NaN where the response never gets there."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    m = t >= t_step
    t, y = t[m] - t_step, y[m]
    size = y_final - y0
    if size == 0.0:
        raise ValueError('step_metrics: zero step size')
    frac = (y - y0) / size          # 0 -> 1 whatever the direction of the step
    i10 = np.argmax(frac >= 0.1) if np.any(frac >= 0.1) else None
    i90 = np.argmax(frac >= 0.9) if np.any(frac >= 0.9) else None
    rise = math.nan
    if i10 is not None and i90 is not None:
        rise = float(_cross(t, frac, i90, 0.9) - _cross(t, frac, i10, 0.1))
    outside = np.abs(frac - 1.0) > band
    if not outside[-1]:
        last = np.nonzero(outside)[0]
        settle = 0.0 if len(last) == 0 else float(t[min(last[-1] + 1, len(t) - 1)])
    else:
        settle = math.nan
    overshoot = max(0.0, float(np.max(frac) - 1.0) * 100.0)
    tail = max(1, len(y) // 20)
    sse = float(y_final - np.mean(y[-tail:]))
    return {'rise_time': rise, 'settling_time': settle, 'overshoot_pct': overshoot,
            'steady_state_error': sse}


def _cross(t, f, i, level):
    """Linear interpolation of the time where f first reaches level at index i."""
    if i == 0:
        return t[0]
    f0, f1 = f[i - 1], f[i]
    return t[i - 1] + (level - f0) / (f1 - f0) * (t[i] - t[i - 1])


def actuator_metrics(t, delta):
    t, delta = np.asarray(t, float), np.asarray(delta, float)
    rate = np.diff(delta) / np.diff(t) if len(t) > 1 else np.zeros(1)
    return {'max_abs_delta_s': float(np.max(np.abs(delta))),
            'max_abs_delta_s_rate': float(np.max(np.abs(rate)))}


def _fundamental(t, y, w):
    a = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
    (s, c, off), *_ = np.linalg.lstsq(a, y, rcond=None)
    return math.hypot(s, c), math.atan2(c, s), off


def sinusoid_metrics(t, ref, y, period, t_start=None):
    """RMS tracking error, and the response's fundamental against the reference's: amplitude
    ratio and phase lag (rad and s; positive when the response lags), from t_start (default one
    period, to skip the transient)."""
    t, ref, y = (np.asarray(v, float) for v in (t, ref, y))
    t_start = t[0] + period if t_start is None else t_start
    m = t >= t_start
    t, ref, y = t[m], ref[m], y[m]
    w = 2.0 * math.pi / period
    ar, pr, _ = _fundamental(t, ref, w)
    ay, py, _ = _fundamental(t, y, w)
    lag = (pr - py + math.pi) % (2.0 * math.pi) - math.pi
    return {'rms_error': float(np.sqrt(np.mean((ref - y) ** 2))),
            'amplitude_ratio': ay / ar if ar > 0 else math.nan,
            'phase_lag_rad': lag, 'phase_lag_s': lag / w}


def disturbance_metrics(t, ref, y, t_dist, band):
    """Peak |ref - y| after t_dist and the recovery time: from t_dist until |ref - y| stays
    within ``band`` (NaN if it never does)."""
    t, ref, y = (np.asarray(v, float) for v in (t, ref, y))
    m = t >= t_dist
    t, e = t[m], np.abs(ref[m] - y[m])
    out = np.nonzero(e > band)[0]
    if len(out) and out[-1] == len(e) - 1:
        rec = math.nan
    else:
        rec = 0.0 if len(out) == 0 else float(t[out[-1] + 1] - t_dist)
    return {'disturbance_peak': float(np.max(e)), 'recovery_time': rec}
