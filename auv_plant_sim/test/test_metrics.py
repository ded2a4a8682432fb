"""Tests of the response metrics (auv_plant_sim.studies.metrics) on signals with known answers.

Families: step (first order: rise tau ln 9, 2 % settling tau ln 50; second order: overshoot
exp(-zeta pi / sqrt(1 - zeta^2))), integrals (IAE, ISE, ITAE of an exponential), sinusoid
(gain and phase lag of a delayed, scaled sine), disturbance (recovery of a decaying offset),
actuator. Signals are sampled at dt = 1e-3 s; tolerances follow from that step.
"""

import math

import numpy as np
from numpy.testing import assert_allclose
import pytest

from auv_plant_sim.studies.metrics import (
    actuator_metrics,
    disturbance_metrics,
    error_integrals,
    sinusoid_metrics,
    step_metrics,
)

DT = 1e-3
TAU = 2.0


def _first_order(t_end=40.0, t_step=0.0, y0=0.0, y1=1.0):
    t = np.arange(0.0, t_end + DT / 2, DT)
    s = np.clip(t - t_step, 0.0, None)
    return t, y0 + (y1 - y0) * (1.0 - np.exp(-s / TAU))


# --- step ------------------------------------------------------------------------------------

def test_first_order_rise_and_settling():
    """1 - exp(-t/tau): rise (10-90 %) tau ln 9, 2 % settling tau ln 50, no overshoot."""
    t, y = _first_order()
    m = step_metrics(t, y, 0.0, 1.0)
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


def test_settling_band_is_configurable():
    """A 5 % band settles at tau ln 20."""
    t, y = _first_order()
    m = step_metrics(t, y, 0.0, 1.0, band=0.05)
    assert TAU * math.log(20.0) <= m['settling_time'] <= TAU * math.log(20.0) + DT


@pytest.mark.parametrize('zeta', [0.2, 0.5, 0.7])
def test_second_order_overshoot(zeta):
    """An underdamped second-order step overshoots by 100 exp(-zeta pi / sqrt(1 - zeta^2)) %."""
    wn = 1.5
    t = np.arange(0.0, 60.0, DT)
    wd = wn * math.sqrt(1.0 - zeta ** 2)
    y = 1.0 - (np.exp(-zeta * wn * t) / math.sqrt(1.0 - zeta ** 2)
               * np.sin(wd * t + math.acos(zeta)))
    m = step_metrics(t, y, 0.0, 1.0)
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


# --- sinusoid --------------------------------------------------------------------------------

@pytest.mark.parametrize('delay', [2.5, -1.0, 0.0])
def test_delayed_sine_gives_its_phase_lag(delay):
    """y = offset + 0.8 A sin(w (t - d)) lags ref by d: phase_lag_s = d, amplitude ratio 0.8."""
    period = 60.0
    w = 2.0 * math.pi / period
    t = np.arange(0.0, 180.0, 0.02)
    ref = 10.0 + 5.0 * np.sin(w * t)
    y = 10.0 + 4.0 * np.sin(w * (t - delay))
    m = sinusoid_metrics(t, ref, y, period)
    # Least squares on whole periods of exact sines: exact to rounding.
    assert m['phase_lag_s'] == pytest.approx(delay, abs=1e-9)
    assert m['phase_lag_rad'] == pytest.approx(w * delay, abs=1e-9)
    assert m['amplitude_ratio'] == pytest.approx(0.8, rel=1e-9)
    # RMS of 5 sin(wt) - 4 sin(wt - phi) is |5 - 4 exp(-j phi)| / sqrt(2).
    expected_rms = abs(5.0 - 4.0 * np.exp(-1j * w * delay)) / math.sqrt(2.0)
    assert m['rms_error'] == pytest.approx(expected_rms, rel=1e-4)


# --- disturbance -----------------------------------------------------------------------------

def test_disturbance_recovery_of_a_decaying_exponential():
    """An offset 2 exp(-(t - 80)/tau) after t = 80 s recovers into a 0.04 band at tau ln 50."""
    t = np.arange(0.0, 160.0, DT)
    ref = np.full_like(t, 10.0)
    y = ref + np.where(t >= 80.0, 2.0 * np.exp(-(t - 80.0) / TAU), 0.0)
    m = disturbance_metrics(t, ref, y, 80.0, band=0.04)
    assert m['disturbance_peak'] == pytest.approx(2.0, abs=1e-12)
    assert TAU * math.log(50.0) <= m['recovery_time'] <= TAU * math.log(50.0) + 2 * DT


def test_disturbance_that_never_recovers_is_nan():
    """An offset that stays outside the band gives a NaN recovery time."""
    t = np.arange(0.0, 10.0, 0.01)
    m = disturbance_metrics(t, np.zeros_like(t), np.where(t >= 5.0, 1.0, 0.0), 5.0, band=0.1)
    assert math.isnan(m['recovery_time'])
    assert m['disturbance_peak'] == 1.0


# --- actuator --------------------------------------------------------------------------------

def test_actuator_metrics():
    """Peak |delta_s| and peak rate of 0.3 sin(2 t) are 0.3 and 0.6 rad/s."""
    t = np.arange(0.0, 10.0, DT)
    m = actuator_metrics(t, 0.3 * np.sin(2.0 * t))
    assert m['max_abs_delta_s'] == pytest.approx(0.3, abs=1e-6)
    # Forward differences: the peak slope is underestimated by ~ (2 dt)^2 / 24 relative.
    assert_allclose(m['max_abs_delta_s_rate'], 0.6, rtol=1e-6)
