"""Tests of the response metrics (auv_plant_sim.studies.metrics) on signals with known answers.

Families: step (first order: rise tau ln 9, 2 % settling tau ln 50; second order: overshoot
exp(-zeta pi / sqrt(1 - zeta^2))), settling that cannot be fooled (a limit cycle ending in the
band, the minimum hold), integrals (IAE, ISE, ITAE of an exponential), sinusoid (gain and
phase lag of a delayed, scaled sine, the phase wrap, the transient skip), disturbance (recovery
of a decaying offset, to the sample), actuator (peak rate with the first jump, activity on
hand-computed sequences), limit cycle (square waves, the window's edge).
Smooth signals are sampled at dt = 1e-3 s and tolerances follow from that step; signals with
an answer on a sample use dt = 0.25 s (exact in binary) and are compared exactly.
"""

import math

import numpy as np
from numpy.testing import assert_allclose
import pytest

from auv_plant_sim.studies.metrics import (
    actuator_activity,
    actuator_metrics,
    DEFAULT_DEPTH_P2P_MAX,
    DEFAULT_LIMIT_CYCLE_WINDOW,
    DEFAULT_MIN_HOLD,
    disturbance_metrics,
    error_integrals,
    limit_cycle_metrics,
    SATURATION_TOL,
    settling,
    sinusoid_metrics,
    step_metrics,
)

DT = 1e-3
TAU = 2.0
Q = 0.25          # a coarse sample period, exact in binary


def _first_order(t_end=40.0, t_step=0.0, y0=0.0, y1=1.0):
    t = np.arange(0.0, t_end + DT / 2, DT)
    s = np.clip(t - t_step, 0.0, None)
    return t, y0 + (y1 - y0) * (1.0 - np.exp(-s / TAU))


def _square_cycle(t, amplitude, period, centre=0.0):
    """centre + amplitude sign(sin(2 pi t / period)), +amplitude on the first half period."""
    return centre + np.where((t % period) < period / 2, amplitude, -amplitude)


def test_defaults():
    """The documented defaults: 5 s hold, a 60 s window, 3 cm depth peak-to-peak, 1e-9 rad."""
    assert (DEFAULT_MIN_HOLD, DEFAULT_LIMIT_CYCLE_WINDOW, DEFAULT_DEPTH_P2P_MAX) == (5.0, 60.0,
                                                                                   0.03)
    assert SATURATION_TOL == 1e-9


# --- step ------------------------------------------------------------------------------------

def test_first_order_rise_and_settling():
    """1 - exp(-t/tau): rise (10-90 %) tau ln 9, 2 % settling tau ln 50, no overshoot."""
    t, y = _first_order()
    m = step_metrics(t, y, 0.0, 1.0)
    assert set(m) == {'rise_time', 'settling_time', 'overshoot_pct', 'steady_state_error'}
    # Linear interpolation between samples: error ~ dt^2 y''/8 relative to the slope, ~1e-7.
    assert m['rise_time'] == pytest.approx(TAU * math.log(9.0), abs=1e-6)
    # Settling is the first sample inside the band: between the exact time and one dt later.
    assert TAU * math.log(50.0) <= m['settling_time'] <= TAU * math.log(50.0) + DT
    assert m['overshoot_pct'] == 0.0
    # The last 5 % of 40 s starts at 38 s = 19 tau: residual error < exp(-19) ~ 6e-9.
    assert m['steady_state_error'] == pytest.approx(0.0, abs=1e-8)


def test_step_metrics_are_direction_and_origin_free():
    """A downward step 20 -> 10 starting at t_step = 5 s gives the same times from t_step."""
    t, y = _first_order(t_end=45.0, t_step=5.0, y0=20.0, y1=10.0)
    m = step_metrics(t, y, 20.0, 10.0, t_step=5.0)
    assert m['rise_time'] == pytest.approx(TAU * math.log(9.0), abs=1e-6)
    assert TAU * math.log(50.0) <= m['settling_time'] <= TAU * math.log(50.0) + DT
    assert m['overshoot_pct'] == 0.0


def test_samples_before_the_step_are_ignored():
    """Before t_step the response sits far off (at 3, 300 % past the target): no overshoot,
    no effect on the rise, and settling is still counted from t_step."""
    t, y = _first_order(t_end=45.0, t_step=5.0)
    y = np.where(t < 5.0, 3.0, y)
    m = step_metrics(t, y, 0.0, 1.0, t_step=5.0)
    assert m['overshoot_pct'] == 0.0
    assert m['rise_time'] == pytest.approx(TAU * math.log(9.0), abs=1e-6)
    assert TAU * math.log(50.0) <= m['settling_time'] <= TAU * math.log(50.0) + DT


def test_settling_band_is_configurable():
    """A 5 % band settles at tau ln 20."""
    t, y = _first_order()
    m = step_metrics(t, y, 0.0, 1.0, band=0.05)
    assert TAU * math.log(20.0) <= m['settling_time'] <= TAU * math.log(20.0) + DT


@pytest.mark.parametrize('zeta', [0.2, 0.5, 0.7])
@pytest.mark.parametrize('y0, y1', [(0.0, 1.0), (20.0, 10.0)])
def test_second_order_overshoot(zeta, y0, y1):
    """An underdamped second-order step overshoots by 100 exp(-zeta pi / sqrt(1 - zeta^2)) %,
    upwards or downwards."""
    wn = 1.5
    t = np.arange(0.0, 60.0, DT)
    wd = wn * math.sqrt(1.0 - zeta ** 2)
    y = 1.0 - (np.exp(-zeta * wn * t) / math.sqrt(1.0 - zeta ** 2)
               * np.sin(wd * t + math.acos(zeta)))
    m = step_metrics(t, y0 + (y1 - y0) * y, y0, y1)
    expected = 100.0 * math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta ** 2))
    # The sampled peak misses the true one by at most (wd dt / 2)^2 / 2 of the swing: < 1e-5 %.
    assert m['overshoot_pct'] == pytest.approx(expected, abs=1e-4)


def test_steady_state_error_and_unreached_levels():
    """A response stuck at 0.5 has steady-state error 0.5 and no rise or settling time."""
    t = np.arange(0.0, 10.0, DT)
    y = 0.5 * (1.0 - np.exp(-t))
    m = step_metrics(t, y, 0.0, 1.0)
    assert math.isnan(m['rise_time']) and math.isnan(m['settling_time'])
    assert m['steady_state_error'] == pytest.approx(0.5, abs=1e-4)
    with pytest.raises(ValueError, match='zero step'):
        step_metrics(t, y, 1.0, 1.0)
    with pytest.raises(ValueError, match='zero step'):
        settling(t, y, 1.0, 1.0)


def test_rise_from_a_response_already_past_ten_percent():
    """y = 0.5 + t / 10 (from 0.5 at the step): the 10 % level is the first sample, t = 0, and
    90 % is reached at t = 4 exactly; rise = 4 s."""
    t = np.arange(0.0, 10.0 + Q / 2, Q)
    m = step_metrics(t, 0.5 + t / 10.0, 0.0, 1.0)
    assert m['rise_time'] == pytest.approx(4.0, abs=1e-12)


def test_response_that_stops_at_ninety_percent_has_a_rise_time():
    """y = min(t / 10, 0.9): 10 % at t = 1 s, 90 % at 9 s, both on samples (t / 10 rounds to
    fl(0.1) and fl(0.9)), and then no higher: rise 8 s, reaching the level counts."""
    t = np.arange(0.0, 20.0 + Q / 2, Q)
    m = step_metrics(t, np.minimum(t / 10.0, 0.9), 0.0, 1.0)
    assert m['rise_time'] == pytest.approx(8.0, abs=1e-12)
    assert math.isnan(m['settling_time'])


def test_rise_time_interpolates_between_samples():
    """A ramp y = t / 8 sampled every 0.25 s reaches 10 % at 0.8 s and 90 % at 7.2 s, both
    between samples: rise = 6.4 s, exact for a linear signal."""
    t = np.arange(0.0, 20.0 + Q / 2, Q)
    m = step_metrics(t, np.minimum(t / 8.0, 1.0), 0.0, 1.0)
    assert m['rise_time'] == pytest.approx(6.4, abs=1e-12)
    # It stays at 1 from t = 8 s (the first sample inside a 2 % band is 7.875 -> 8.0 s).
    assert m['settling_time'] == 8.0


def test_steady_state_error_is_the_mean_of_the_last_five_percent():
    """y = sample index on 1000 samples: the last 5 % are 50 samples, 950..999, mean 974.5;
    with fewer than 20 samples it is the last sample alone."""
    k = np.arange(1000.0)
    m = step_metrics(k, k, 0.0, 1000.0)
    assert m['steady_state_error'] == 1000.0 - 974.5
    k = np.arange(10.0)
    assert step_metrics(k, k, 0.0, 100.0)['steady_state_error'] == 100.0 - 9.0


# --- settling that cannot be fooled ----------------------------------------------------------

def test_settling_reports_the_flag_and_hold():
    """The first-order step: settled, held from the settling sample to the 40 s end."""
    t, y = _first_order()
    s = settling(t, y, 0.0, 1.0)
    assert set(s) == {'settling_time', 'settled', 'hold_time'}
    assert s['settled'] is True
    assert s['hold_time'] == pytest.approx(40.0 - s['settling_time'], abs=1e-12)
    assert s['settling_time'] == step_metrics(t, y, 0.0, 1.0)['settling_time']


def test_limit_cycle_ending_inside_the_band_is_not_settled():
    """A +-0.3 m square-wave limit cycle about 10 m (period 20 s) on a 0 -> 10 m step, whose
    last 2 s are in the 2 % band (the issue's 118 s in a 120 s run): not settled."""
    t = np.arange(0.0, 120.0 + Q / 2, Q)
    y = np.where(t < 118.0, _square_cycle(t, 0.3, 20.0, 10.0), 10.0)
    s = settling(t, y, 0.0, 10.0)
    assert s['settled'] is False and math.isnan(s['settling_time'])
    assert s['hold_time'] == 2.0
    assert math.isnan(step_metrics(t, y, 0.0, 10.0)['settling_time'])
    # Asked for a hold of at most 2 s it does count as settled, at 118 s.
    assert settling(t, y, 0.0, 10.0, min_hold=2.0)['settling_time'] == 118.0
    assert step_metrics(t, y, 0.0, 10.0, min_hold=2.0)['settling_time'] == 118.0


def test_minimum_hold_boundary():
    """Out of the band until t = 115 s, then in it to 120 s: held 5 s exactly, settled with
    the default hold (the bound is inclusive, within float rounding of k * dt at 50 Hz), not
    settled asking 5 s + 1 us."""
    dt = 0.02
    t = np.arange(6001) * dt
    y = np.where(t < 115.0 - dt / 2, 0.5, 1.0)
    s = settling(t, y, 0.0, 1.0)
    assert s['settled'] is True
    assert s['settling_time'] == pytest.approx(115.0, abs=1e-9)
    assert s['hold_time'] == pytest.approx(5.0, abs=1e-9)
    assert math.isnan(settling(t, y, 0.0, 1.0, min_hold=5.0 + 1e-6)['settling_time'])


def test_last_sample_outside_is_not_settled():
    """A response inside the band that leaves it at the last sample: NaN, held 0 s."""
    t = np.arange(0.0, 60.0 + Q / 2, Q)
    y = np.where(t < 60.0, 1.0, 2.0)
    s = settling(t, y, 0.0, 1.0, min_hold=0.0)
    assert s == {'settling_time': s['settling_time'], 'settled': False, 'hold_time': 0.0}
    assert math.isnan(s['settling_time'])


def test_band_edge_counts_as_inside():
    """|frac - 1| equal to the band (0.25, exact in binary) is inside; just beyond is not."""
    t = np.arange(0.0, 20.0 + Q / 2, Q)
    y = np.where(t < 4.0, 0.0, 0.75)
    assert settling(t, y, 0.0, 1.0, band=0.25)['settling_time'] == 4.0
    assert math.isnan(settling(t, y, 0.0, 1.0, band=0.25 - 1e-9)['settling_time'])


def test_never_outside_settles_at_zero():
    """A response inside the band from the step on settles at 0, held the whole run; settling
    counts from t_step, and only the samples from t_step on."""
    t = np.arange(0.0, 20.0 + Q / 2, Q)
    y = np.where(t < 3.0, 0.0, 1.0)
    s = settling(t, y, 0.0, 1.0, t_step=3.0)
    assert s == {'settling_time': 0.0, 'settled': True, 'hold_time': 17.0}
    assert settling(t, y, 0.0, 1.0, t_step=2.0)['settling_time'] == 1.0
    # The sample at t_step belongs to the response: here it is the only one outside the band.
    y = np.where(t <= 3.0, 0.0, 1.0)
    assert settling(t, y, 0.0, 1.0, t_step=3.0)['settling_time'] == Q


def test_lists_are_accepted():
    """Every metric takes plain sequences as well as arrays, with the same result."""
    t = np.arange(0.0, 70.0 + Q / 2, Q)
    y = 1.0 - np.exp(-t / TAU)
    d = 0.4 * np.exp(-t / TAU)
    for f, args in ((step_metrics, (t, y, 0.0, 1.0)), (settling, (t, y, 0.0, 1.0)),
                    (error_integrals, (t, y)), (actuator_metrics, (t, d)),
                    (actuator_activity, (t, d, 0.4)), (limit_cycle_metrics, (t, y, d)),
                    (sinusoid_metrics, (t, np.sin(t), y, 2.0 * math.pi)),
                    (disturbance_metrics, (t, np.ones_like(t), y, 1.0, 0.1))):
        lists = [a.tolist() if isinstance(a, np.ndarray) else a for a in args]
        assert f(*lists) == f(*args), f.__name__


# --- integrals -------------------------------------------------------------------------------

@pytest.mark.parametrize('sign', [1.0, -1.0])
def test_error_integrals_of_an_exponential(sign):
    """For e = +-exp(-t/tau) on [0, T]: IAE, ISE and ITAE equal their closed forms."""
    t_end = 10.0
    t = np.arange(0.0, t_end + DT / 2, DT)
    e = sign * np.exp(-t / TAU)
    m = error_integrals(t, e)
    q = math.exp(-t_end / TAU)
    # Trapezoid rule: error ~ dt^2 / 12 |f'| ~ 1e-7 relative.
    assert m['iae'] == pytest.approx(TAU * (1.0 - q), rel=1e-6)
    assert m['ise'] == pytest.approx(TAU / 2.0 * (1.0 - q * q), rel=1e-6)
    assert m['itae'] == pytest.approx(TAU ** 2 * (1.0 - q * (1.0 + t_end / TAU)), rel=1e-6)


def test_error_integrals_from_t0():
    """With t0, integration starts there and ITAE weighs by (t - t0)."""
    t = np.arange(0.0, 10.0 + DT / 2, DT)
    m = error_integrals(t, np.ones_like(t), t0=4.0)
    assert m['iae'] == pytest.approx(6.0, rel=1e-9)
    assert m['itae'] == pytest.approx(18.0, rel=1e-6)


def test_error_integrals_on_two_samples_and_one():
    """Two samples are one trapezoid; one sample integrates to 0."""
    m = error_integrals(np.array([1.0, 3.0]), np.array([1.0, -3.0]))
    assert m == {'iae': 4.0, 'ise': 10.0, 'itae': 6.0}
    assert error_integrals(np.array([1.0]), np.array([2.0])) == {'iae': 0.0, 'ise': 0.0,
                                                                 'itae': 0.0}


# --- sinusoid --------------------------------------------------------------------------------

@pytest.mark.parametrize('delay, lag', [(2.5, 2.5), (-1.0, -1.0), (0.0, 0.0),
                                        (29.0, 29.0), (-29.0, -29.0),
                                        (36.0, -24.0), (-36.0, 24.0), (31.0, -29.0)])
def test_delayed_sine_gives_its_phase_lag(delay, lag):
    """y = offset + 0.8 A sin(w (t - d)) lags ref by d, wrapped into [-T/2, T/2): a delay of
    0.6 T reads as a lead of 0.4 T. Amplitude ratio 0.8."""
    period = 60.0
    w = 2.0 * math.pi / period
    t = np.arange(0.0, 180.0, 0.02)
    ref = 10.0 + 5.0 * np.sin(w * t)
    y = 10.0 + 4.0 * np.sin(w * (t - delay))
    m = sinusoid_metrics(t, ref, y, period)
    assert set(m) == {'rms_error', 'amplitude_ratio', 'phase_lag_rad', 'phase_lag_s'}
    # Least squares of an exact sine on the model sin, cos, 1: exact to rounding.
    assert m['phase_lag_s'] == pytest.approx(lag, abs=1e-9)
    assert m['phase_lag_rad'] == pytest.approx(w * lag, abs=1e-9)
    assert m['amplitude_ratio'] == pytest.approx(0.8, rel=1e-9)
    # RMS of 5 sin(wt) - 4 sin(wt - phi) is |5 - 4 exp(-j phi)| / sqrt(2).
    expected_rms = abs(5.0 - 4.0 * np.exp(-1j * w * delay)) / math.sqrt(2.0)
    assert m['rms_error'] == pytest.approx(expected_rms, rel=1e-4)


def test_phase_wrap_at_half_a_period():
    """A response in antiphase (delay T/2) reads as -pi: the wrap is [-pi, pi)."""
    period = 60.0
    t = np.arange(0.0, 180.0, 0.02)
    ref = np.sin(2.0 * math.pi * t / period)
    m = sinusoid_metrics(t, ref, -ref, period)
    assert m['phase_lag_rad'] == pytest.approx(-math.pi, abs=1e-9)


def test_transient_is_skipped_for_one_period():
    """A response that is the reference plus a large transient during the first period after
    the first sample (t from 5 s, T = 60 s: transient on [5, 65)) scores as perfect tracking;
    the sample at t_start itself is counted (a unit spike there gives RMS sqrt(1 / N))."""
    period = 60.0
    t = np.arange(5.0, 245.0, Q)
    ref = 10.0 + 5.0 * np.sin(2.0 * math.pi * t / period)
    y = ref + np.where(t < 65.0, 30.0 * np.cos(t), 0.0)
    m = sinusoid_metrics(t, ref, y, period)
    assert m['rms_error'] == 0.0
    assert m['amplitude_ratio'] == pytest.approx(1.0, abs=1e-12)
    assert m['phase_lag_rad'] == pytest.approx(0.0, abs=1e-12)
    n = np.count_nonzero(t >= 65.0)
    spiked = y + np.where(t == 65.0, 1.0, 0.0)
    assert sinusoid_metrics(t, ref, spiked, period)['rms_error'] == pytest.approx(
        math.sqrt(1.0 / n), rel=1e-12)
    # An explicit t_start: from 125 s the transient is skipped too; from 5 s it is not.
    spiked = y + np.where(t == 125.0, 1.0, 0.0)
    n = np.count_nonzero(t >= 125.0)
    assert sinusoid_metrics(t, ref, spiked, period, t_start=125.0)['rms_error'] == (
        pytest.approx(math.sqrt(1.0 / n), rel=1e-12))
    assert sinusoid_metrics(t, ref, y, period, t_start=5.0)['rms_error'] > 1.0


@pytest.mark.parametrize('offset', [0.0, 10.0, -1e4])
def test_constant_reference_has_no_amplitude_ratio(offset):
    """A reference without a fundamental (its fitted amplitude is rounding, ~1e-15 of its
    size) gives a NaN amplitude ratio, not 1e14; a 1 um sine on 10 m still counts."""
    t = np.arange(0.0, 120.0, Q)
    y = 10.0 + np.sin(2.0 * math.pi * t / 60.0)
    assert math.isnan(sinusoid_metrics(t, np.full_like(t, offset), y, 60.0)['amplitude_ratio'])
    ref = 10.0 + 1e-6 * np.sin(2.0 * math.pi * t / 60.0)
    assert sinusoid_metrics(t, ref, y, 60.0)['amplitude_ratio'] == pytest.approx(1e6, rel=1e-6)


# --- disturbance -----------------------------------------------------------------------------

def test_disturbance_recovery_of_a_decaying_exponential():
    """An offset 2 exp(-(t - 80)/tau) after t = 80 s recovers into a 0.04 band at tau ln 50;
    the 5 m error before 80 s is not part of it."""
    t = np.arange(0.0, 160.0, DT)
    ref = np.full_like(t, 10.0)
    y = ref + np.where(t >= 80.0, 2.0 * np.exp(-(t - 80.0) / TAU), 5.0)
    m = disturbance_metrics(t, ref, y, 80.0, band=0.04)
    assert set(m) == {'disturbance_peak', 'recovery_time'}
    assert m['disturbance_peak'] == pytest.approx(2.0, abs=1e-12)
    # The first sample inside the band: between the exact time and one dt later.
    assert TAU * math.log(50.0) <= m['recovery_time'] <= TAU * math.log(50.0) + DT


def test_disturbance_recovery_to_the_sample():
    """An error 1 m on [80, 83) s then 0, sampled every 0.25 s: the last sample out is 82.75 s,
    the first in 83 s; recovery 3 s exactly. The sample at t_dist is part of the window."""
    t = np.arange(0.0, 160.0, Q)
    e = np.where((t >= 80.0) & (t < 83.0), 1.0, 0.0)
    m = disturbance_metrics(t, np.zeros_like(t), e, 80.0, band=0.5)
    assert m == {'disturbance_peak': 1.0, 'recovery_time': 3.0}
    e = np.where(t == 80.0, 1.0, 0.0)
    assert disturbance_metrics(t, np.zeros_like(t), e, 80.0, band=0.5)['recovery_time'] == Q
    # Never outside the band after t_dist: recovered at once, whatever came before.
    e = np.where(t < 80.0, 3.0, 0.25)
    assert disturbance_metrics(t, np.zeros_like(t), e, 80.0, band=0.5) == {
        'disturbance_peak': 0.25, 'recovery_time': 0.0}
    # On the band's edge counts as inside.
    e = np.where((t >= 80.0) & (t < 83.0), 1.0, 0.5)
    assert disturbance_metrics(t, np.zeros_like(t), e, 80.0, band=0.5)['recovery_time'] == 3.0


def test_disturbance_that_never_recovers_is_nan():
    """An offset that stays outside the band gives a NaN recovery time."""
    t = np.arange(0.0, 10.0, 0.01)
    m = disturbance_metrics(t, np.zeros_like(t), np.where(t >= 5.0, 1.0, 0.0), 5.0, band=0.1)
    assert math.isnan(m['recovery_time'])
    assert m['disturbance_peak'] == 1.0


def test_disturbance_recovery_needs_the_minimum_hold():
    """A square-wave limit cycle after the disturbance whose last 2 s are in the band is not
    recovered; with a hold of 2 s it is, at 78 s after t_dist."""
    t = np.arange(0.0, 160.0 + Q / 2, Q)
    e = np.where((t >= 80.0) & (t < 158.0), _square_cycle(t, 1.0, 10.0), 0.0)
    z = np.zeros_like(t)
    assert math.isnan(disturbance_metrics(t, z, e, 80.0, band=0.5)['recovery_time'])
    assert disturbance_metrics(t, z, e, 80.0, band=0.5, min_hold=2.0)['recovery_time'] == 78.0


# --- actuator --------------------------------------------------------------------------------

def test_actuator_metrics():
    """Peak |delta_s| and peak rate of 0.3 sin(2 t) are 0.3 and 0.6 rad/s."""
    t = np.arange(0.0, 10.0, DT)
    m = actuator_metrics(t, 0.3 * np.sin(2.0 * t))
    assert set(m) == {'max_abs_delta_s', 'max_abs_delta_s_rate'}
    assert m['max_abs_delta_s'] == pytest.approx(0.3, abs=1e-6)
    # Forward differences: the peak slope is underestimated by ~ (2 dt)^2 / 24 relative.
    assert_allclose(m['max_abs_delta_s_rate'], 0.6, rtol=1e-6)


def test_actuator_metrics_count_the_first_jump():
    """A command of -0.4 rad from the first sample (50 Hz) is a 0 -> -0.4 jump in one period,
    20 rad/s; from an actuator already at -0.4 (delta0) there is no motion, and delta0=None
    leaves the first jump out."""
    t = np.arange(100) * 0.02
    d = np.full_like(t, -0.4)
    m = actuator_metrics(t, d)
    assert m['max_abs_delta_s'] == 0.4
    assert m['max_abs_delta_s_rate'] == pytest.approx(20.0, rel=1e-12)
    assert actuator_metrics(t, d, delta0=-0.4)['max_abs_delta_s_rate'] == 0.0
    assert actuator_metrics(t, d, delta0=None)['max_abs_delta_s_rate'] == 0.0
    with pytest.raises(ValueError, match='two samples'):
        actuator_metrics(t[:1], d[:1])


def test_actuator_activity_on_a_hand_computed_sequence():
    """t = 0, 1, 3, 4; delta = 0.4, 0, -0.4, -0.4 from 0: jumps 0.4, -0.4, -0.4, 0 over
    periods 1, 1, 2, 1 (the first one the first period), rates 0.4, -0.4, -0.2, 0 rad/s over
    5 s: RMS sqrt(0.4 / 5), total variation 1.2 / 5, peak 0.4; holds 1, 2, 1, 1 s (the last one
    the last period): saturated 3/5."""
    t = np.array([0.0, 1.0, 3.0, 4.0])
    d = np.array([0.4, 0.0, -0.4, -0.4])
    m = actuator_activity(t, d, delta_limit=0.4)
    assert set(m) == {'delta_s_rate_rms', 'delta_s_tv_per_s', 'max_abs_delta_s_rate',
                      'saturated_fraction'}
    assert m['delta_s_rate_rms'] == pytest.approx(math.sqrt(0.08), rel=1e-12)
    assert m['delta_s_tv_per_s'] == pytest.approx(0.24, rel=1e-12)
    assert m['max_abs_delta_s_rate'] == pytest.approx(0.4, rel=1e-12)
    assert m['saturated_fraction'] == pytest.approx(0.6, rel=1e-12)
    assert actuator_metrics(t, d)['max_abs_delta_s_rate'] == pytest.approx(0.4, rel=1e-12)
    # Started at 0.4, the first jump is 0: RMS sqrt(0.24 / 5), variation 0.8 / 5.
    m = actuator_activity(t, d, delta_limit=0.4, delta0=0.4)
    assert m['delta_s_rate_rms'] == pytest.approx(math.sqrt(0.048), rel=1e-12)
    assert m['delta_s_tv_per_s'] == pytest.approx(0.16, rel=1e-12)
    m = actuator_activity(t, d, delta0=None)
    assert m['delta_s_tv_per_s'] == pytest.approx(0.16, rel=1e-12)
    # Over the last 1 s: the commands at 3 and 4 s, jumps -0.4 and 0 over 2 s and 1 s, both
    # at the limit; over the last 3 s (from 1 s, included): rates -0.4, -0.2, 0 over 1, 2, 1 s.
    m = actuator_activity(t, d, delta_limit=0.4, window=1.0)
    assert m['delta_s_rate_rms'] == pytest.approx(math.sqrt(0.08 / 3.0), rel=1e-12)
    assert m['delta_s_tv_per_s'] == pytest.approx(0.4 / 3.0, rel=1e-12)
    assert m['max_abs_delta_s_rate'] == pytest.approx(0.2, rel=1e-12)
    assert m['saturated_fraction'] == 1.0
    m = actuator_activity(t, d, delta_limit=0.4, window=3.0)
    assert m['delta_s_rate_rms'] == pytest.approx(math.sqrt(0.06), rel=1e-12)
    assert m['delta_s_tv_per_s'] == pytest.approx(0.2, rel=1e-12)
    assert m['saturated_fraction'] == pytest.approx(0.5, rel=1e-12)
    assert actuator_activity(t, d, window=4.0) == actuator_activity(t, d)
    with pytest.raises(ValueError, match='shorter than the window'):
        actuator_activity(t, d, window=4.5)
    # Two samples are enough, one is not.
    m = actuator_activity(t[:2], d[:2], delta_limit=0.4)
    assert (m['delta_s_tv_per_s'], m['saturated_fraction']) == (0.4, 0.5)
    assert actuator_metrics(t[:2], d[:2])['max_abs_delta_s_rate'] == 0.4
    with pytest.raises(ValueError, match='two samples'):
        actuator_activity(t[:1], d[:1])


def test_actuator_activity_of_a_bang_bang_limit_cycle():
    """delta_s = +-0.4 rad square wave of period 2 s at 50 Hz, starting at +0.4 from 0: the
    first jump 0.4 and then 2 x 0.8 per period; always saturated, in both directions."""
    dt = 0.02
    t = np.arange(500) * dt                       # 10 s, 5 periods, 9 reversals
    d = _square_cycle(t, 0.4, 2.0)
    m = actuator_activity(t, d, delta_limit=0.4)
    span = 500 * dt
    assert m['delta_s_tv_per_s'] == pytest.approx((0.4 + 9 * 0.8) / span, rel=1e-9)
    assert m['delta_s_rate_rms'] == pytest.approx(
        math.sqrt(((0.4 / dt) ** 2 + 9 * (0.8 / dt) ** 2) * dt / span), rel=1e-9)
    assert m['max_abs_delta_s_rate'] == pytest.approx(0.8 / dt, rel=1e-9)
    assert m['saturated_fraction'] == 1.0


def test_saturated_fraction_tolerance_and_absence_of_a_limit():
    """Half the time at the limit within 1e-9 rad (+-), half 1 urad inside: 0.5. No limit: NaN.
    A sine of amplitude 0.3 on a 0.4 limit is never saturated."""
    t = np.arange(8) * Q
    lim = 0.4
    d = np.array([lim, -lim, lim - 0.5 * SATURATION_TOL, -lim + 0.5 * SATURATION_TOL,
                  lim - 1e-6, -lim + 1e-6, 0.0, 0.1])
    assert actuator_activity(t, d, delta_limit=lim)['saturated_fraction'] == 0.5
    assert math.isnan(actuator_activity(t, d)['saturated_fraction'])
    t = np.arange(0.0, 10.0, DT)
    assert actuator_activity(t, 0.3 * np.sin(2.0 * t), lim)['saturated_fraction'] == 0.0


def test_actuator_activity_of_a_sine():
    """A sin(w t), A = 0.3, w = pi (T = 2 s) on [0, 10] s (from 0, no first jump), over the
    span 10 s + dt: rate RMS A w sqrt(5 / span) (the integral of cos^2 over 5 periods is 5 s),
    total variation 5 x 4 A / span (the peaks fall on samples)."""
    a, w = 0.3, math.pi
    t = np.arange(0.0, 10.0 + DT / 2, DT)
    m = actuator_activity(t, a * np.sin(w * t))
    span = 10.0 + DT
    # Differences over dt are mean slopes: the RMS is low by (w dt)^2 / 24 ~ 4e-7 relative.
    assert m['delta_s_rate_rms'] == pytest.approx(a * w * math.sqrt(5.0 / span), rel=1e-6)
    assert m['delta_s_tv_per_s'] == pytest.approx(5 * 4 * a / span, rel=1e-9)


# --- limit cycle -----------------------------------------------------------------------------

def _quiet_then(t, late):
    return np.where(t >= 40.0, late, 0.0)


def test_square_wave_limit_cycle_is_detected():
    """Depth +-0.1 m and delta_s +-0.4 rad square waves: peak-to-peak 0.2 m and 0.8 rad over
    the last 60 s of a 120 s run, a limit cycle."""
    t = np.arange(0.0, 120.0 + Q / 2, Q)
    z = _square_cycle(t, 0.1, 10.0, 10.0)
    d = _square_cycle(t, 0.4, 10.0)
    m = limit_cycle_metrics(t, z, d)
    assert set(m) == {'depth_p2p', 'delta_s_p2p', 'limit_cycle'}
    assert m['depth_p2p'] == pytest.approx(0.2, abs=1e-12)
    assert m['delta_s_p2p'] == pytest.approx(0.8, abs=1e-12)
    assert m['limit_cycle'] is True


def test_converged_run_is_not_a_limit_cycle():
    """A first-order approach to 10 m (tau = 2 s) over 120 s is still to 1e-12 m over the last
    60 s, and delta_s decays the same way: no limit cycle. A large transient that ends before
    the window (t < 60 s) is ignored; a longer window sees it."""
    t = np.arange(0.0, 120.0 + Q / 2, Q)
    z = 10.0 * (1.0 - np.exp(-t / TAU))
    d = 0.4 * np.exp(-t / TAU)
    m = limit_cycle_metrics(t, z, d)
    assert m['depth_p2p'] < 1e-11 and m['delta_s_p2p'] < 1e-12
    assert m['limit_cycle'] is False
    assert limit_cycle_metrics(t, z, d, window=120.0)['limit_cycle'] is True


def test_limit_cycle_window_edge():
    """A 1 m spike at t = 60 s exactly is in the last 60 s of a 120 s run; at 59.75 s it is
    not. With window = 30 s the spike at 60 s is out, one at 90 s in."""
    t = np.arange(0.0, 120.0 + Q / 2, Q)
    zero = np.zeros_like(t)
    for t_spike, window, inside in ((60.0, 60.0, True), (59.75, 60.0, False),
                                    (60.0, 30.0, False), (90.0, 30.0, True)):
        z = np.where(t == t_spike, 1.0, 0.0)
        m = limit_cycle_metrics(t, z, zero, window=window)
        assert m['depth_p2p'] == (1.0 if inside else 0.0), (t_spike, window)
        assert m['limit_cycle'] is inside


def test_limit_cycle_thresholds():
    """Depth p2p at the threshold (0.25 m, exact) is not a limit cycle, just above it is; the
    default is 3 cm. delta_s p2p counts only when a threshold is given, and then strictly."""
    t = np.arange(0.0, 60.0 + Q / 2, Q)
    d = _square_cycle(t, 0.25, 4.0)                # p2p 0.5 rad
    z = _square_cycle(t, 0.125, 4.0, 10.0)         # p2p 0.25 m
    assert limit_cycle_metrics(t, z, d, depth_p2p_max=0.25)['limit_cycle'] is False
    assert limit_cycle_metrics(t, z, d, depth_p2p_max=0.25 - 1e-9)['limit_cycle'] is True
    z = _square_cycle(t, 0.015, 4.0)               # p2p 0.03 m (2 x fl(0.015) = fl(0.03))
    assert limit_cycle_metrics(t, z, d)['limit_cycle'] is False
    assert limit_cycle_metrics(t, 1.01 * z - 0.1, d)['limit_cycle'] is True
    z = np.full_like(t, 10.0)
    assert limit_cycle_metrics(t, z, d, delta_s_p2p_max=0.5)['limit_cycle'] is False
    assert limit_cycle_metrics(t, z, d, delta_s_p2p_max=0.5 - 1e-9)['limit_cycle'] is True


def test_limit_cycle_uses_true_depth_when_given():
    """Measured depth with 0.2 m of square noise, true depth still: the true depth decides."""
    t = np.arange(0.0, 60.0 + Q / 2, Q)
    noisy = _square_cycle(t, 0.1, 0.5, 10.0)
    still = np.full_like(t, 10.0)
    zero = np.zeros_like(t)
    m = limit_cycle_metrics(t, noisy, zero, depth_true=still)
    assert m['depth_p2p'] == 0.0 and m['limit_cycle'] is False
    assert limit_cycle_metrics(t, noisy, zero)['limit_cycle'] is True


def test_limit_cycle_needs_a_run_as_long_as_the_window():
    """A 59.75 s run has no 60 s window: refused. Exactly 60 s (from t = 5 s) is accepted."""
    t = np.arange(0.0, 59.75 + Q / 2, Q)
    with pytest.raises(ValueError, match='shorter than the window'):
        limit_cycle_metrics(t, np.zeros_like(t), np.zeros_like(t))
    t = np.arange(5.0, 65.0 + Q / 2, Q)
    z = np.where(t == 5.0, 1.0, 0.0)
    assert limit_cycle_metrics(t, z, np.zeros_like(t))['depth_p2p'] == 1.0
    with pytest.raises(ValueError, match='shorter than the window'):
        limit_cycle_metrics(t[1:], z[1:], np.zeros_like(t[1:]))
