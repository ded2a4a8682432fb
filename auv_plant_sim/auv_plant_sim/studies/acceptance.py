"""The measures of the vehicle acceptance criteria, on ``metrics.py`` (one implementation).

``simulate`` and the ``acceptance`` report (``acceptance_report.py``) state the issue-9 and
issue-13 criteria in these terms: a settling band in metres, overshoot of a step from y0, the
peak-to-peak of the last minute, actuator activity with the first command's jump. Each is the
corresponding function of ``auv_plant_sim.studies.metrics`` with the criteria's arguments.
"""

import numpy as np

from auv_plant_sim.studies import metrics

__all__ = ['settling_time', 'overshoot_pct', 'peak_to_peak', 'actuator_activity']


def settling_time(t, y, y0, y1, band):
    """Settling of the step y0 -> y1 from t[0] into ``band`` metres, held to the end of the
    run for at least ``metrics.DEFAULT_MIN_HOLD`` s; NaN otherwise (``metrics.settling``)."""
    return metrics.settling(t, y, y0, y1, t_step=float(t[0]),
                            band=band / abs(y1 - y0))['settling_time']


def overshoot_pct(t, y, y0, y1):
    """Overshoot of the step y0 -> y1, % of the step (``metrics.step_metrics``)."""
    return metrics.step_metrics(t, y, y0, y1, t_step=float(t[0]))['overshoot_pct']


def peak_to_peak(t, y, window=60.0):
    """Peak-to-peak of y over the last ``window`` s (the limit-cycle measure of
    ``metrics.limit_cycle_metrics``, also for runs shorter than the window)."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    return float(np.ptp(y[t >= t[-1] - window]))


def actuator_activity(t, delta, limit, window=None, prev=0.0):
    """RMS and max of the delta_s rate (the first command's jump from ``prev`` included),
    the fraction of time at the limit over the last ``window`` s (the whole run when None), and
    the largest |delta_s| (``metrics.actuator_activity``; 'max_rate' is over the whole run)."""
    act = metrics.actuator_activity(t, delta, delta_limit=limit, delta0=prev, window=window)
    whole = act if window is None else metrics.actuator_activity(t, delta, delta_limit=limit,
                                                                 delta0=prev)
    return {'rms_rate': act['delta_s_rate_rms'], 'max_rate': whole['max_abs_delta_s_rate'],
            'max_abs': float(np.max(np.abs(delta))), 'saturated': act['saturated_fraction']}
